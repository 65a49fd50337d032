"""Bad input: a clear error naming the parameter, the value and what is allowed."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from msic.cli.main import main
from msic.core.design import design_steps
from msic.core.move import plan_move
from msic.errors import IllConditionedError, InfeasibleError, MsicError


@pytest.mark.parametrize("freqs, needle", [
    ([4.7, -1.0], "positive"), ([4.7, 0.0], "positive"), ([4.7, float("nan")], "finite"),
    ([4.7, float("inf")], "finite"), ([4.7, 4.7], "distinct"), ([], "at least one"),
])
def test_bad_frequencies(freqs, needle):
    with pytest.raises(MsicError, match=needle) as exc:
        design_steps(freqs, 1.0, 0.4)
    assert exc.value.parameter == "freqs"


@pytest.mark.parametrize("kw", [dict(a_max=0.0), dict(a_max=-1.0), dict(v_max=0.0),
                                dict(v_max=float("nan")), dict(distance=-1.0)])
def test_bad_limits(kw):
    with pytest.raises(MsicError) as exc:
        plan_move([4.707, 6.275], **kw)
    assert exc.value.parameter in kw


def test_tau_a_that_breaks_a_max_names_the_smallest_feasible():
    msg = r"smallest feasible tau_a reaching v_max=0.4 m/s is 1\.38"
    with pytest.raises(InfeasibleError, match=msg) as exc:
        plan_move([4.707, 6.275, 10.98], 1.0, 0.4, 1.5, tau_a=1.2)
    assert exc.value.parameter == "tau_a"


def test_singular_tau_a_is_refused_with_a_neighbourhood():
    # w dtau = 2 pi: every step's S and D vanish together, so M is singular
    with pytest.raises(IllConditionedError, match=r"try tau_a in \[") as exc:
        design_steps([2 * np.pi], 3.0, 1.0)
    assert exc.value.parameter == "tau_a"


def test_too_many_modes():
    with pytest.raises(MsicError, match="cannot be solved reliably"):
        design_steps(np.linspace(1, 30, 13), 5.0, 1.0, zvd_modes="all")


def test_damping_out_of_range():
    with pytest.raises(MsicError, match="zeta"):
        design_steps([4.7], 1.0, 0.4, zetas=[1.0])


@pytest.mark.parametrize("args, needle", [
    (["--freqs", "4.7,abc"], "freqs"), (["--freqs", "4.7,-2"], "freqs"),
    (["--a-max", "0"], "a_max"), (["--v-max", "-1"], "v_max"),
    (["--tau-a", "1.0"], "smallest feasible"), (["--freqs", "4.7,4.7"], "distinct"),
    (["--robust", "ei", "--band", "0.1"], "band"), (["--from", "/nonexistent.json"], "from"),
    (["--zvd-modes", "1"], "zvd_modes"), (["--robust", "zvd", "--zvd-modes", "5"], "zvd_modes"),
])
def test_cli_bad_input_exits_2(args, needle):
    res = CliRunner().invoke(main, ["design", *args])
    assert res.exit_code == 2, res.output
    assert needle in res.output
    assert "Traceback" not in res.output


def test_cli_json_contract(tmp_path):
    res = CliRunner().invoke(main, ["design", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    for key in ("tau_a", "T", "s_a", "v_cruise", "steps", "residual"):
        assert key in d
    assert len(d["steps"]) == 7 and set(d["steps"][0]) == {"t", "a"}
    assert len(d["residual"]) == 3 and max(d["residual"]) < 1e-9
    assert d["T"] == pytest.approx(d["tau_a"] + 1.5 / 0.4)
    # the file `msic identify` writes is accepted by --from
    f = tmp_path / "modes.json"
    f.write_text(json.dumps({"freqs": [4.707, 6.275], "zeta": [0.01, 0.02]}))
    res2 = CliRunner().invoke(main, ["design", "--from", str(f), "--json"])
    assert res2.exit_code == 0, res2.output
    d2 = json.loads(res2.output)
    assert d2["freqs"] == [4.707, 6.275] and d2["zeta"] == [0.01, 0.02]


def test_cli_short_distance_reports_lower_cruise():
    res = CliRunner().invoke(main, ["design", "--distance", "0.3", "--json"])
    d = json.loads(res.output)
    assert d["v_cruise"] < 0.4 and d["limited_by"] == "distance"
    assert d["tau_c"] >= 0 and d["end_position"] == pytest.approx(0.3, abs=1e-12)
    assert max(d["residual"]) < 1e-9


def test_cli_table_and_plot(tmp_path):
    png = tmp_path / "d.png"
    res = CliRunner().invoke(main, ["design", "--robust", "zvd", "--zvd-modes", "1,2",
                                    "--plot", str(png)])
    assert res.exit_code == 0, res.output
    assert "MSIC-ZVD: 11 steps" in res.output and "tau_a =" in res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
