"""``msic simulate``, ``msic sweep``, ``msic identify`` end to end."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from msic.cli.identify import identify_cmd
from msic.cli.main import main
from msic.cli.sim import simulate_cmd
from msic.cli.sweep import sweep_cmd
from msic.errors import MsicError
from msic.studies.inputs import command_from_json

PNG = b"\x89PNG\r\n\x1a\n"


def run(cmd, args):
    res = CliRunner().invoke(cmd, args)
    assert "Traceback" not in res.output
    return res


def ok(cmd, args):
    res = run(cmd, args)
    assert res.exit_code == 0, (res.output, res.stderr, res.exception)
    return res


def test_registered_in_the_msic_group():
    for name in ("simulate", "sweep", "identify"):
        assert name in main.commands


def test_simulate_prints_frequencies_and_the_paper_check():
    out = ok(main, ["simulate"]).stdout
    assert "modes (rad/s): 4.65" in out
    assert "within the FFT resolution" in out
    assert "vib_amp (Eq. 14)" in out and "eta_rms" in out


def test_simulate_json_has_the_contract_keys():
    s = json.loads(ok(simulate_cmd, ["--json"]).stdout)
    for k in ("omegas", "T", "theta_rms", "eta_rms", "eta_peak", "vib_amp"):
        assert k in s
    assert abs(s["omegas"][0] - 4.707) <= 0.78 and abs(s["omegas"][1] - 6.275) <= 0.78
    assert s["vib_amp"] == pytest.approx(s["theta_rms"] + s["eta_rms"] / 0.025)
    t = json.loads(ok(simulate_cmd, ["--command", "torb", "--json"]).stdout)
    assert t["T"] == pytest.approx(4.15)
    assert t["eta_rms"] > 5 * s["eta_rms"]


def test_simulate_accepts_the_design_json_and_a_generic_profile(tmp_path):
    # design from the plant's own first three modes, as `msic design --json` prints it
    s = json.loads(ok(simulate_cmd, ["--json"]).stdout)
    d = json.loads(ok(main, ["design", "--freqs", ",".join(map(str, s["omegas"][:3])),
                             "--json"]).stdout)
    f = tmp_path / "design.json"
    f.write_text(json.dumps(d))
    s2 = json.loads(ok(simulate_cmd, ["--command", str(f), "--json"]).stdout)
    assert s2["T"] == pytest.approx(s["T"], rel=1e-9)
    assert s2["eta_rms"] == pytest.approx(s["eta_rms"], rel=1e-6)
    g = tmp_path / "profile.json"
    g.write_text(json.dumps({"t": [0, 0.4, 3.75, 4.15], "a": [1, 0, -1]}))
    s3 = json.loads(ok(simulate_cmd, ["--command", str(g), "--json"]).stdout)
    s4 = json.loads(ok(simulate_cmd, ["--command", "torb", "--json"]).stdout)
    assert s3["eta_rms"] == pytest.approx(s4["eta_rms"], rel=1e-12)


def test_simulate_writes_csv_and_plot_atomically(tmp_path):
    csv, png = tmp_path / "r.csv", tmp_path / "r.png"
    ok(simulate_cmd, ["--csv", str(csv), "--plot", str(png), "--nonlinear"])
    head = csv.read_text().splitlines()[0].split(",")
    assert head[:7] == ["t", "accel", "velocity", "position", "theta", "eta_rel", "eta_abs"]
    assert "theta_nl" in head
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (801, 10)
    assert png.read_bytes()[:8] == PNG
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.png"]


def test_simulate_nonlinear_json():
    s = json.loads(ok(simulate_cmd, ["--command", "torb", "--nonlinear", "--json"]).stdout)
    assert s["nonlinear"]["theta_max_dev"] > 0
    assert s["nonlinear"]["eta_rms"] == pytest.approx(s["eta_rms"], rel=0.2)


@pytest.mark.parametrize("args,word", [
    (["--h", "0.2"], "h="), (["--h", "-0.01"], "h="), (["--l", "0"], "l="),
    (["--command", "nonexistent.json"], "command"), (["--n-slosh", "0"], "n_slosh"),
    (["--zeta", "abc"], "zeta"), (["--dt", "0"], "dt"), (["--design-modes", "9"], "modes"),
    (["--tau-a", "0.5"], "tau_a"),
])
def test_simulate_bad_input_exits_2(args, word):
    res = run(simulate_cmd, args)
    assert res.exit_code == 2
    assert res.stderr.startswith("error: ") and word in res.stderr


def test_bad_command_json(tmp_path):
    for text in ("{not json", "[1, 2]", '{"foo": 1}', '{"t": [0, 1], "a": [1, 2]}',
                 '{"steps": [{"t": 0}], "tau_a": 1, "T": 3}'):
        f = tmp_path / "c.json"
        f.write_text(text)
        res = run(simulate_cmd, ["--command", str(f)])
        assert res.exit_code == 2 and res.stderr.startswith("error: "), text


def test_command_from_design_json_rebuilds_the_move():
    d = {"tau_a": 1.0, "T": 5.0, "steps": [{"t": 0.0, "a": 0.2}, {"t": 0.5, "a": 0.6}]}
    c = command_from_json(d)
    assert c.T == pytest.approx(5.0)
    assert c.profile.v_end == pytest.approx(0.0, abs=1e-15)
    assert c.profile.velocity([1.0, 2.5])[1] == pytest.approx(0.4)


def test_table2_flag():
    out = ok(simulate_cmd, ["--table2"]).stdout
    assert "TORB" in out and "paper" in out
    assert out.count("fastest") == 4


def test_sweep_with_progress_and_plot(tmp_path):
    png = tmp_path / "s.png"
    res = ok(sweep_cmd, ["--n", "3", "--tau-extra", "0", "--zvd", "--plot", str(png),
                         "--json"])
    s = json.loads(res.stdout)
    assert s["param"] == "h" and len(s["values"]) == 3
    assert s["values"][0] == pytest.approx(0.0125) and s["values"][-1] == pytest.approx(0.0375)
    assert len(s["variants"]) == 2
    assert "sweep" in res.stderr
    assert png.read_bytes()[:8] == PNG
    # at the design point the sloshing is smallest for each command, off it larger
    for v in s["variants"]:
        assert v["vib_amp"][1] <= max(v["vib_amp"][0], v["vib_amp"][2])


def test_sweep_length_text():
    out = ok(sweep_cmd, ["--param", "l", "--n", "3", "--tau-extra", "0"]).stdout
    assert "l (cm)" in out


@pytest.mark.parametrize("args", [["--range", "1.5"], ["--n", "1"], ["--tau-extra", "-1"]])
def test_sweep_bad_input(args):
    res = run(sweep_cmd, args)
    assert res.exit_code == 2 and res.stderr.startswith("error: ")


def test_simulate_then_identify_then_design(tmp_path):
    csv, js = tmp_path / "torb.csv", tmp_path / "modes.json"
    ok(simulate_cmd, ["--command", "torb", "--zeta", "0.02", "--csv", str(csv), "--t-end",
                      "9"])
    # the free response after TORB stops at 4.15 s
    res = ok(identify_cmd, [str(csv), "--signal", "eta_rel", "--t-start", "4.15", "--modes",
                            "2", "--out", str(js)])
    assert "plain FFT bin" in res.output
    data = json.loads(js.read_text())
    sim = json.loads(ok(simulate_cmd, ["--json"]).stdout)
    assert np.allclose(data["freqs"], sim["omegas"][:2], rtol=1e-4)
    assert np.allclose(data["zeta"], 0.02, rtol=1e-3)
    d = json.loads(ok(main, ["design", "--from", str(js), "--json"]).stdout)
    assert d["freqs"] == pytest.approx(data["freqs"])


def test_identify_json(tmp_path):
    csv = tmp_path / "r.csv"
    ok(simulate_cmd, ["--command", "torb", "--zeta", "0.03", "--csv", str(csv)])
    s = json.loads(ok(identify_cmd, [str(csv), "--signal", "theta", "--signal", "eta_rel",
                                     "--t-start", "4.2", "--json"]).stdout)
    assert {"freqs", "zeta", "freqs_std", "resolution"} <= set(s)
    assert s["record"]["signals"] == ["theta", "eta_rel"]


@pytest.mark.parametrize("setup,args,word", [
    ("", [], "empty"),
    ("t,y\n0,1\n0.02,2\n0.01,3\n" + "".join(f"{1 + i},{i}\n" for i in range(20)), [],
     "increasing"),
    ("t,y\n" + "".join(f"{i * 0.01},{np.sin(3 * i * 0.01)}\n" for i in range(100)),
     ["--fmin", "0.5"], "period"),
    ("t,y\n" + "".join(f"{i * 0.01},{np.sin(3 * i * 0.01)}\n" for i in range(100)),
     ["--signal", "z"], "signal"),
])
def test_identify_bad_input_exits_2(tmp_path, setup, args, word):
    f = tmp_path / "r.csv"
    f.write_text(setup)
    res = run(identify_cmd, [str(f), *args])
    assert res.exit_code == 2
    assert res.stderr.startswith("error: ") and word in res.stderr


def test_identify_missing_file():
    res = run(identify_cmd, ["/nonexistent/r.csv"])
    assert res.exit_code == 2 and res.stderr.startswith("error: ")


def test_design_json_whose_steps_miss_v_cruise_is_refused():
    d = {"tau_a": 1.0, "T": 5.0, "v_cruise": 0.5,
         "steps": [{"t": 0.0, "a": 0.2}, {"t": 0.5, "a": 0.6}]}
    with pytest.raises(MsicError) as exc:
        command_from_json(d)
    assert "v_cruise" in str(exc.value)
