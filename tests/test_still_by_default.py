"""Still by default (issue 27 item 6): msic-codegen designs from the crane model's modes that
the rule of :mod:`msic.studies.still` needs, and the load is still on all of them.

Judged by an independent computation: the table as the drive plays it, integrated by
scipy's ODE solver on the crane model with all its modes (msic.plant.model.ode_reference,
not the closed form the rule uses), and with one and two more sloshing modes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from msic.baselines.torb import torb
from msic.grid.playback import sampled_profile
from msic.plant.model.crane import CraneParams
from msic.plant.model.ode_reference import simulate_linear_ode
from msic.plant.model.slosh_model import modal_model
from msic.plant.model.wall import wall_residual
from msic.studies.still import STILL_FRACTION, choose_modes
from msic_codegen.cli.main import main
from msic_codegen.design.regenerate import parse_options
from msic_codegen.header.reader import parse_header
from msic_codegen.spec.table_spec import PlantModes, TableSpec

TODAY_WALL_M, TODAY_SWING_RAD, TODAY_T_S = 0.168e-3, 7.5e-6, 5.080
"""The default table's residual on the built-in crane and its T before this rule (issue 27:
designed from the paper's three modes), the figures the issue asks 20x below, T within 3 %."""


def _generate(tmp_path: Path, *args: str) -> tuple[dict, Path]:
    out = tmp_path / "drive_table.h"
    res = CliRunner().invoke(main, ["--rate", "1000", "-o", str(out), "--json", *args])
    assert res.exit_code == 0, res.output
    return json.loads(res.output[res.output.index("{"):]), out


def _free_peaks(model, played, seconds: float = 20.0) -> tuple[float, float]:
    """Largest |eta| and |theta| after the move, by the ODE solver (dense in time)."""
    t = played.duration + np.linspace(0.0, seconds, 20001)
    r = simulate_linear_ode(model, played, t)
    return float(np.max(np.abs(r.eta_rel))), float(np.max(np.abs(r.theta)))


def test_the_default_table_is_still_on_every_mode_and_barely_longer(tmp_path: Path) -> None:
    s, out = _generate(tmp_path)
    mc = s["mode_choice"]
    assert mc["met"] and mc["n_model"] == 7 and 4 <= mc["n_modes"] <= 7
    assert len(s["freqs"]) == mc["n_modes"] and mc["reference"] == "torb"
    assert parse_options(out.read_text())["--plant-modes"] == "auto"
    out3 = tmp_path / "three.h"                 # the last -o is the one written
    three, _ = _generate(tmp_path, "--plant-modes", "3", "-o", str(out3))
    assert "mode_choice" not in three and three["T"] < s["T"] <= 1.03 * TODAY_T_S
    played, played3 = ([parse_header(f.read_text())[0].playback().profile()
                        for f in (out, out3)])
    model = modal_model(CraneParams(), 6)
    wall, swing = _free_peaks(model, played)
    assert wall <= TODAY_WALL_M / 20 and swing <= TODAY_SWING_RAD / 20, (wall, swing)
    # the closed form the rule and the summary use agrees with the ODE's dense record
    assert wall <= mc["wall_residual_m"] * (1 + 1e-6) + 1e-12
    assert wall >= 0.5 * mc["wall_residual_m"]
    # beyond the model the wall has not converged at the micrometre level (the higher
    # sloshing modes' wall coefficients grow as fast as a step command excites them less),
    # but it stays below what the three-mode table leaves there
    for k in (1, 2):
        more = modal_model(CraneParams(), 6 + k)
        w, sw = _free_peaks(more, played)
        w3, sw3 = _free_peaks(more, played3)
        assert w < w3 and sw < sw3, (k, w, w3, sw, sw3)
        assert abs(w - mc[f"wall_residual_plus{k}_m"]) <= 0.5 * mc[f"wall_residual_plus{k}_m"]
    # what is left is what the summary names: the modes not designed from
    assert [m["mode"] for m in mc["left_out"]] == list(range(mc["n_modes"] + 1, 8))


def test_the_rule_takes_the_fewest_modes_that_meet_it() -> None:
    """One mode fewer than the choice leaves more than the fraction of the rigid-body
    move's residual (judged again here, from the tables' own playback)."""
    spec = TableSpec(plant=PlantModes(n_modes=None))
    mc = spec.mode_choice
    assert mc is not None and spec.plant.n_modes == mc.n_modes == len(spec.modes.freqs)
    model = modal_model(CraneParams(), 6)
    ref = wall_residual(model, sampled_profile(torb().profile, 1000))
    for n, ok in ((mc.n_modes - 1, False), (mc.n_modes, True)):
        tab_spec = TableSpec(plant=PlantModes(n_modes=n))
        from msic.grid.quantize import quantize_exact

        played = quantize_exact(tab_spec.modes, 1000, 1.0, 0.4, 1.5).profile
        wall, swing = wall_residual(model, played)
        meets = wall <= STILL_FRACTION * ref[0] and swing <= STILL_FRACTION * ref[1]
        assert meets == ok, (n, wall, swing, ref)


def test_where_the_modes_it_needs_are_above_nyquist_it_says_so(tmp_path: Path) -> None:
    """At 10 Hz the two highest sloshing modes (33.2, 36.8 rad/s) are above the Nyquist
    frequency: five modes are designed from, the rule is not met, and the warning and the
    summary name what is left."""
    out = tmp_path / "t.h"
    res = CliRunner().invoke(main, ["--rate", "10", "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.output[res.output.index("{"):])
    mc = s["mode_choice"]
    assert not mc["met"] and mc["n_modes"] == 5
    assert [round(m["freq"], 1) for m in mc["left_out"]] == [33.2, 36.8]
    assert any("--plant-modes auto" in w for w in s["warnings"])
    assert "not met" in out.read_text()


def test_auto_is_refused_where_it_has_no_model(tmp_path: Path) -> None:
    res = CliRunner().invoke(main, ["--freqs", "4.65,6.47", "--plant-modes", "auto", "-o",
                                    str(tmp_path / "t.h")])
    assert res.exit_code == 2 and "plant_modes" in res.output, res.output
    res = CliRunner().invoke(main, ["--plant-modes", "many", "-o", str(tmp_path / "t.h")])
    assert res.exit_code == 2 and "plant-modes" in res.output, res.output
    hdr = tmp_path / "d.h"          # never written: the refusals come before any design
    _generate(tmp_path)
    res = CliRunner().invoke(main, ["validate", str(tmp_path / "drive_table.h"), "--plant",
                                    "--plant-modes", "auto"])
    assert res.exit_code == 2 and "plant_modes=auto" in res.output, res.output
    assert not hdr.exists()


def test_a_header_whose_recorded_choice_was_edited_is_refused(tmp_path: Path) -> None:
    """The choice is recorded as ``--plant-modes auto`` and regenerated by choosing again;
    a number there is not what msic-codegen writes."""
    _, out = _generate(tmp_path)
    res = CliRunner().invoke(main, ["validate", str(out)])
    assert res.exit_code == 0, res.output
    text = out.read_text()
    out.write_text(text.replace("--plant-modes auto", "--plant-modes 5"))
    res = CliRunner().invoke(main, ["validate", str(out)])
    assert res.exit_code != 0 and "--plant-modes" in res.output, res.output


@pytest.mark.parametrize("fraction", [0.0, 1.0, -1e-3])
def test_the_rule_refuses_a_fraction_outside_0_1(fraction: float) -> None:
    from msic.errors import InputError

    model = modal_model(CraneParams(), 6)
    with pytest.raises(InputError, match="fraction"):
        choose_modes(model, lambda n: torb().profile, lambda: torb().profile, fraction)
