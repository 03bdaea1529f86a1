"""The benchmark scripts run and report (their figures are checked by people,
not by tests: machines are shared and noisy)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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
