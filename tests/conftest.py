"""Shared fixtures: the paper's nominal case, the built-in crane, the default drive table."""

from __future__ import annotations

import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    # one BLAS thread a worker (set before numpy loads): -n auto already puts a worker on
    # every core, and each worker's own BLAS pool oversubscribed them (suite 4:30 -> 2:42)
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

from pathlib import Path  # noqa: E402

import numpy as np
import pytest

from msic.core.nominal import NOMINAL_A_MAX, NOMINAL_DISTANCE, NOMINAL_FREQS, NOMINAL_V_MAX


@pytest.fixture(scope="session")
def paper_freqs() -> np.ndarray:
    """The paper's identified 4.707, 6.275, 10.98 rad/s (section 4.2.1)."""
    return np.asarray(NOMINAL_FREQS, dtype=float)


@pytest.fixture(scope="session")
def nominal_move() -> dict[str, float]:
    """The paper's nominal move: a_max (m/s^2), v_max (m/s), distance (m)."""
    return {"a_max": NOMINAL_A_MAX, "v_max": NOMINAL_V_MAX, "distance": NOMINAL_DISTANCE}


@pytest.fixture(scope="session")
def crane():
    """The built-in crane at the paper's geometry (h/W = 0.1, l/H = 3)."""
    from msic.plant.model.crane import CraneParams

    return CraneParams()


@pytest.fixture(scope="session")
def crane_model(crane):
    """Its modal model with six sloshing modes (the simulator's default)."""
    from msic.plant.model.slosh_model import modal_model

    return modal_model(crane, 6)


@pytest.fixture(scope="session")
def header(tmp_path_factory) -> Path:
    """The paper-frequency drive table the HIL tests stream (``msic_hil.run.testing``), written
    once per session; a test module may override it with its own ``header``."""
    from msic_hil.run.testing import write_default_header

    return write_default_header(tmp_path_factory.mktemp("nominal_table") / "drive_table.h")


@pytest.fixture(scope="session")
def default_header(tmp_path_factory) -> Path:
    """``msic-codegen --rate 1000`` on its defaults, written once per session."""
    from click.testing import CliRunner

    from msic_codegen.cli.main import main

    path = tmp_path_factory.mktemp("default_table") / "drive_table.h"
    res = CliRunner().invoke(main, ["--rate", "1000", "-o", str(path)])
    assert res.exit_code == 0, res.output
    return path


def _zoh_residual(acc_si: np.ndarray, rate: int, w: np.ndarray, z: np.ndarray,
                  v: float) -> float:
    """Residual amplitude * w / v after the move, by scipy's exact zero-order hold."""
    from scipy.signal import cont2discrete, dlsim

    worst = 0.0
    for wi, zi in zip(w, z, strict=True):
        A = np.array([[0.0, 1.0], [-wi**2, -2 * zi * wi]])
        sysd = cont2discrete((A, np.array([[0.0], [1.0]]), np.eye(2), np.zeros((2, 1))),
                             1.0 / rate, method="zoh")
        _, _, x = dlsim(sysd, np.concatenate((acc_si, [0.0])))
        q, qd = x[-1]
        wd = wi * np.sqrt(1 - zi**2)
        amp = np.hypot(q, (qd + zi * wi * q) / wd)
        worst = max(worst, amp * wi / v)
    return worst


@pytest.fixture(scope="session")
def zoh_residual():
    """Residual after a per-tick acceleration record by scipy's zero-order hold (independent of
    the project's jump sums): ``f(acc_si, rate, w, z, v) -> amplitude * w / v``, worst mode."""
    return _zoh_residual


@pytest.fixture(scope="session")
def planner_header(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The default crane's run-time planner header (``msic-codegen --rate 1000 --units counts
    --distance-range 0.005,1.5``), written once; tests read it, never write beside it."""
    from click.testing import CliRunner

    from msic_codegen.cli.main import main

    out = tmp_path_factory.mktemp("planner") / "p.h"
    r = CliRunner().invoke(main, ["--rate", "1000", "--units", "counts", "--distance-range",
                                  "0.005,1.5", "-o", str(out)])
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture
def drive_master():
    """The virtual drive in this process, its CANopen master (the ``canopen`` library's) and
    the EMCYs the master receives: ``(RemoteNode, CanopenDrive, list)``."""
    from msic_hil.drive.axis import DriveConfig
    from msic_hil.drive.node import CanopenDrive
    from msic_hil.run.testing import canopen_master, default_plant

    drive = CanopenDrive(DriveConfig(), default_plant())
    with canopen_master(drive) as (_, node, _bus):
        emcys: list = []
        node.emcy.add_callback(emcys.append)
        yield node, drive, emcys
