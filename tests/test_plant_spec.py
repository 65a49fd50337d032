"""One crane specification (msic.plant.model.spec.PlantSpec) for codegen, the drive and the stream;
``msic-hil stream`` simulates the crane its table was designed for."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from msic.errors import DesignError, InputError
from msic.plant.model.crane import CraneParams
from msic.plant.model.slosh_model import modal_model
from msic.plant.model.spec import PlantSpec
from msic_codegen.header.reader import header_text, read_header
from msic_codegen.spec.table_spec import PLANT_SLOSH_MODES, PlantModes
from msic_hil.master.commission.table import TablePlant, load_table, table_plant
from msic_hil.run.stream import stream_plant
from msic_hil.sim.plant_config import PlantConfig, config_from_options
from msic_hil.sim.residual import predict_residual


def _codegen(path: Path, *args: str) -> Path:
    from click.testing import CliRunner

    from msic_codegen.cli.main import main

    res = CliRunner().invoke(main, ["--rate", "1000", *args, "-o", str(path)])
    assert res.exit_code == 0, res.output
    return path


@pytest.fixture(scope="module")
def bounded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A table designed for h/W 0.2, l/H 2 whose header records it (PLANT_ macros)."""
    return _codegen(tmp_path_factory.mktemp("plant") / "bounded.h", "--h-over-w", "0.2",
                    "--l-over-h", "2", "--quantize", "optimal", "--eta-max", "0.02")


def test_the_default_spec_is_table_1_and_its_ratios_the_same_crane() -> None:
    assert PlantSpec().params() == CraneParams() == PlantSpec.from_ratios().params()
    assert (PlantSpec().h_over_w, PlantSpec().l_over_h) == (0.1, 3.0)
    spec = PlantSpec.from_ratios(0.2, 2.0)
    assert spec.params() == CraneParams.from_ratios(0.2, 2.0)
    assert (spec.h_over_w, spec.l_over_h) == (0.2, 2.0)
    over = PlantSpec((("h", 0.05), ("l", 0.25)))
    assert over.params() == spec.params() and over.h_over_w == pytest.approx(0.2)


def test_its_model_is_the_crane_models_cut_to_the_modes_asked() -> None:
    ref = modal_model(CraneParams.from_ratios(0.2, 2.0), n_slosh=PLANT_SLOSH_MODES)
    full = PlantSpec.from_ratios(0.2, 2.0).model()
    assert np.array_equal(full.freqs, ref.freqs) and np.array_equal(full.p, ref.p)
    cut = PlantSpec.from_ratios(0.2, 2.0).model(3)
    assert np.array_equal(cut.freqs, ref.freqs[:3])
    # codegen's crane model is this spec's
    assert np.array_equal(PlantModes(0.2, 2.0, 3).model().freqs, cut.freqs)
    assert PlantModes(0.2, 2.0, 3).plant_spec == PlantSpec.from_ratios(0.2, 2.0)
    damped = PlantSpec(n_slosh=2, zeta=(0.01,)).model()
    assert damped.freqs.size == 3 and np.all(damped.zetas == 0.01)


def test_what_the_crane_refuses_is_named() -> None:
    with pytest.raises(DesignError, match="h-over-w"):
        PlantSpec.from_ratios(0.7, 3.0).params()
    with pytest.raises(DesignError, match="parameter"):
        PlantSpec((("depht", 0.1),)).params()
    with pytest.raises(DesignError, match="parameter"):
        PlantSpec((("depht", 0.1),), ratios=(0.2, 2.0)).params()
    with pytest.raises(InputError, match="crane"):
        PlantSpec((("h", 0.03),), ratios=(0.2, 2.0))


def test_plant_config_is_the_spec_plus_bare_modes_its_dict_unchanged() -> None:
    cfg = config_from_options(["h=0.03"], 4, "0.01", None)
    assert cfg == PlantConfig((("h", 0.03),), 4, (0.01,), None)
    assert cfg.to_dict() == {"crane": {"h": 0.03}, "n_slosh": 4, "zeta": [0.01], "freqs": None}
    assert PlantConfig().to_dict() == {"crane": {}, "n_slosh": 6, "zeta": None, "freqs": None}
    bare = config_from_options([], 6, None, "3,7")
    assert bare.to_dict()["freqs"] == [3.0, 7.0]
    assert np.array_equal(bare.build().freqs, [3.0, 7.0])
    assert PlantConfig.from_ratios(0.2, 2.0).to_dict()["crane"] == {"h": 0.05, "l": 0.25}
    with pytest.raises(InputError, match="freqs"):
        PlantConfig(freqs=(3.0,), ratios=(0.2, 2.0)).build()
    a, b = PlantConfig().build(), PlantConfig.from_ratios(0.1, 3.0).build()
    assert np.array_equal(a.freqs, b.freqs) and np.array_equal(a.c_eta, b.c_eta)


def test_a_header_names_its_design_crane(tmp_path: Path, bounded: Path,
                                         default_header: Path) -> None:
    assert load_table(bounded).plant == TablePlant(0.2, 2.0, "table")
    assert load_table(default_header).plant == TablePlant(0.1, 3.0, "default")
    freqs = _codegen(tmp_path / "freqs.h", "--freqs", "4.707,6.275,10.98")
    assert load_table(freqs).plant == TablePlant()          # bare modes: no crane
    sched = _codegen(tmp_path / "sched.h", "--h-over-w", "0.2", "--units", "counts",
                     "--distance-range", "0.01,1", "--schedule", "0.15,0.25,2",
                     "--schedule-bound", "1")
    assert load_table(sched).plant == TablePlant(0.2, 3.0, "options")
    text = header_text(default_header)
    assert table_plant(read_header(default_header), text).source == "default"
    # designed from the crane at other ratios, no bound: its options line records them (it
    # recorded nothing: the stream simulated the default crane for it)
    plain = _codegen(tmp_path / "plain.h", "--h-over-w", "0.2", "--l-over-h", "2")
    assert load_table(plain).plant == TablePlant(0.2, 2.0, "options")
    from msic_codegen.design.regenerate import regenerate, regenerated_problem

    assert regenerated_problem(plain.read_text()) is None       # validate accepts it
    again = regenerate(header_text(plain)).spec
    assert again.plant == PlantModes(0.2, 2.0, len(read_header(plain).freqs))
    assert again.mode_choice is not None       # chosen again by the rule, as recorded


def test_the_stream_takes_the_tables_crane_unless_told_otherwise(bounded: Path) -> None:
    tab = load_table(bounded)
    cfg, info = stream_plant(config_from_options([], 6, None, None), tab, True)
    assert cfg == PlantConfig.from_ratios(0.2, 2.0)
    assert info == {"h_over_w": 0.2, "l_over_h": 2.0, "source": "table"}
    cfg, info = stream_plant(config_from_options([], 3, "0.01", None), tab, True)
    assert cfg == PlantConfig.from_ratios(0.2, 2.0, 3, (0.01,))     # its model set as asked
    cfg, info = stream_plant(config_from_options(["h=0.03"], 6, None, None), tab, True)
    assert cfg == PlantConfig((("h", 0.03),)) and info["source"] == "given"
    assert info["h_over_w"] == pytest.approx(0.12)
    cfg, info = stream_plant(config_from_options([], 6, None, "3,7"), tab, True)
    assert info == {"h_over_w": None, "l_over_h": None, "source": "given"}
    # a drive on a bus moves its own crane: predicted for the options' (Table 1) as before
    cfg, info = stream_plant(config_from_options([], 6, None, None), tab, False)
    assert cfg == PlantConfig() and info["source"] == "default"


def test_stream_cli_simulates_the_crane_the_table_was_designed_for(bounded: Path) -> None:
    env = dict(os.environ)
    env.pop("CAN_INTERFACE", None)
    p = subprocess.run([sys.executable, "-c", "from msic_hil.cli.hil import main; main()",
                        "stream", str(bounded), "--json", "--settle", "0.5"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["plant"] == {"h_over_w": 0.2, "l_over_h": 2.0, "source": "table"}
    assert s["stop_reason"] is None and s["frames_lost"] == 0
    tab = load_table(bounded)

    def predicted(cfg: PlantConfig) -> float:
        return predict_residual(cfg.build(), tab.position_counts, tab.counts_per_m, tab.rate,
                                s["settle_ticks"]).theta

    own = predicted(PlantConfig.from_ratios(0.2, 2.0))
    assert s["predicted_residual_theta"] == pytest.approx(own, rel=1e-12)
    assert abs(s["residual_theta"] - own) <= 1e-9
    assert predicted(PlantConfig()) > 100 * own       # the default crane swings far more
