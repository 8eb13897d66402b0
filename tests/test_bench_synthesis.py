"""The synthesis benchmarks run (tiny sizes; their figures are not checked: benchmarks print, tests don't time)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"


@pytest.mark.slow
@pytest.mark.parametrize(("script", "args"), [("decode.py", ["--iters", "5", "--warmup", "1"]),
                                             ("seams.py", ["--walks", "2", "--clips", "2"])])
def test_benchmark_runs_and_prints_its_figures(script, args):
    out = subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "p99" in out.stdout or "jump" in out.stdout
