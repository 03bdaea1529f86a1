"""The benchmark scripts run and report (their figures are checked by people,
not by tests: machines are shared and noisy)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

BENCHES = Path(__file__).resolve().parents[1] / "benches"


@pytest.mark.parametrize(
    "script, args",
    [
        ("spectral.py", ["--quick"]),
        ("acquisition.py", ["--seeds", "1"]),
        ("grasp_generation.py", ["--quick", "--repeats", "1"]),
        ("grasp_success.py", ["--quick"]),
    ],
)
def test_benchmark_runs_and_reports_its_target(script: str, args: list[str]) -> None:
    out = subprocess.run(
        [sys.executable, str(BENCHES / script), *args], capture_output=True, text=True, check=True
    ).stdout
    assert "target" in out and ("PASS" in out or "MISS" in out)


def test_the_grasp_success_jaws_close_at_their_set_speed() -> None:
    """In free air each finger follows its set point at CLOSING_SPEED: a set
    point stepped to closed drove the pads in at over 1 m/s, knocking light
    objects out of the jaws."""
    sys.path.insert(0, str(BENCHES))
    try:
        import grasp_success as gs
    finally:
        sys.path.remove(str(BENCHES))
    from spectele.cell.scene import Cell

    model, ids = gs.build_world(Cell())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    fingers = [model.jnt_qposadr[model.actuator_trnid[a, 0]] for a in ids["acts"]]
    gs.close_jaws(model, data, ids, 0.0, 0.1)
    travelled = data.qpos[fingers]
    assert np.all(np.abs(travelled - gs.CLOSING_SPEED * 0.1) < 0.002), travelled
