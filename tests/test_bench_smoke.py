"""The benchmark scripts run and print their figures (small sizes; speed is not asserted)."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).parents[1] / "bench"


def bench(script: str, *args: str) -> str:
    """stdout of a bench script; a failure shows the script's stderr."""
    r = subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True, text=True)
    assert r.returncode == 0, f"{script} exited {r.returncode}:\n{r.stderr[-3000:]}"
    return r.stdout


def test_numerics_benchmark_prints_figures():
    out = bench("numerics.py", "--runs", "50", "--repeats", "1")
    assert len(re.findall(r"median\s+\d+\.\d+ s", out)) == 4, out


@pytest.mark.graph
def test_graph_benchmark_prints_figures():
    out = bench("graph.py", "--repeats", "1", "--runs", "2")
    assert len(re.findall(r"\d+ steps/s", out)) == 4, out


def test_solver_batch_benchmark_prints_figures():
    out = bench("solver_batch.py", "--problems", "2", "--repeats", "1")
    assert re.search(r"ratio \d+\.\d+x", out) and re.search(r"compiled vs numpy passes: \d+\.\d+x", out), out
    assert len(re.findall(r"median \d+\.\d+ ms per iteration", out)) == 2, out


@pytest.mark.graph
def test_soak_benchmark_counts_nothing_lost():
    out = bench("soak.py", "--steps", "300")
    assert "lost + duplicated + out of order = 0" in out, out
    assert len(re.findall(r"lost 0  duplicated 0  out of order 0", out)) == 5, out


def test_sweep_benchmark_prints_figures():
    out = bench("sweep.py", "--points", "2", "--chunk", "1")
    assert re.search(r"dask, 2 workers: \d+\.\d+ points/s", out) and re.search(r"solves \d+\.\d+ s per point", out), out
