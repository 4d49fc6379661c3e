"""Every benchmark script runs end to end in its quick mode: a benchmark that no longer matches the code
fails here, not in a user's hands.  The figures themselves are not asserted (docs/performance.md)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "benchmarks"


def run_quick(script: str, *args: str, timeout: float = 900) -> str:
    """stdout of ``python benchmarks/SCRIPT --quick ARGS``; fails with its stderr when it exits non-zero."""
    proc = subprocess.run([sys.executable, str(BENCH / script), "--quick", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout, env=dict(os.environ, MPLBACKEND="Agg"))
    assert proc.returncode == 0, f"{script} --quick exited {proc.returncode}:\n{proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    return proc.stdout


def test_every_benchmark_script_is_covered_here():
    covered = {"bench_mc.py", "bench_dem.py", "bench_campaign.py", "bench_mpi.py", "bench_engines.py"}
    assert {p.name for p in BENCH.glob("bench_*.py")} <= covered


@pytest.mark.slow
def test_bench_mc_quick():
    out = run_quick("bench_mc.py")
    assert "M samples/s/core (Numba)" in out and "trial moves/s" in out and "% of the u's trial moves/s" in out


@pytest.mark.slow
@pytest.mark.liggghts
def test_bench_dem_quick():
    out = run_quick("bench_dem.py")
    for line in ("collapse deck:", "quick prepare + collapse:", ".vtu parsing:", "checkpoints:",
                 "preparation checkpoints:"):
        assert line in out, out


@pytest.mark.slow
@pytest.mark.liggghts
def test_bench_campaign_quick():
    out = run_quick("bench_campaign.py")
    assert "throughput 2 workers / 1 worker" in out and "status on 1000 runs" in out, out


@pytest.mark.slow
@pytest.mark.liggghts
def test_bench_mpi_quick(tmp_path):
    out = run_quick("bench_mpi.py", "--root", str(tmp_path / "mpi"))
    assert "mpirun -np 2 is" in out, out


@pytest.mark.parametrize("script, args", [("bench_dem.py", ["7"]), ("bench_mpi.py", ["--seconds", "0"])])
def test_bad_benchmark_arguments_are_one_line_errors(script, args):
    proc = subprocess.run([sys.executable, str(BENCH / script), *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith(f"{script}: error:")


@pytest.mark.slow
@pytest.mark.liggghts
def test_bench_engines_quick():
    pytest.importorskip("mujoco")  # the optional engine: CI installs it
    out = run_quick("bench_engines.py")
    assert "core-s per sim s" in out and "MuJoCo (noslip 3, last window) / LIGGGHTS =" in out, out
