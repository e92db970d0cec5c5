"""Smoke test of the benchmarks (``benchmarks/run.py --quick``): tiny sizes, a few
seconds. Checks only that every item runs and that goeformal and the peer libraries give
the same answers; timings are never checked."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

for _mod in ("hmmlearn", "pomegranate", "torch", "mdptoolbox", "quantecon", "nashpy",
             "pygambit", "threadpoolctl", "matplotlib"):
    pytest.importorskip(_mod)

ROOT = Path(__file__).resolve().parent.parent


def _load_run():
    spec = importlib.util.spec_from_file_location("goeformal_benchmarks_run",
                                                  ROOT / "benchmarks" / "run.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quick_benchmarks_run_and_agree(tmp_path):
    run = _load_run()
    report = tmp_path / "report.json"
    rc = run.main(["--quick", "--no-profile", "--json", str(report), "--out", str(tmp_path)])
    rep = json.loads(report.read_text())
    assert rep["answers_agree"] == {"smoothing": True, "mpi": True, "game": True}
    assert rc == 0
    for case in rep["smoothing"]["cases"]:
        for peer in run.PEERS_1:
            assert case[peer]["max_abs_diff"] <= run.POSTERIOR_ATOL
    for peer in run.PEERS_1:
        assert rep["smoothing"]["peer_trace_case"]["peers"][peer]["agree"]
    for case in rep["mpi"]["cases"]:
        assert all(case[p]["same_sigma"] for p in run.PEERS_2)
    for case in rep["game"]["cases"]:
        assert all(case[m]["status"] == "ok" for m in run.GAME_METHODS)
        assert case["max_abs_value_diff"] <= run.VALUE_ATOL
    assert (tmp_path / "performance.md").read_text().startswith("# Performance")
    assert {p.name for p in (tmp_path / "img").glob("perf_*.png")} == {
        "perf_smoothing.png", "perf_mpi.png", "perf_game.png"}


def test_mdp_arrays_are_stochastic_and_forbid_late_waits():
    run = _load_run()
    import numpy as np

    from goeformal.chains import paper_chain
    from goeformal.scheduling import SchedulingProblem

    prob = SchedulingProblem(paper_chain(6, 32, theta_reading="inverse"), beta=0.5, t_max=3)
    (W, Pu), R, r_pen = run.mdp_arrays(prob, sparse=False)
    assert np.allclose(W.sum(axis=1), 1) and np.allclose(Pu.sum(axis=1), 1)
    assert np.all(R[2::3, 0] == r_pen) and r_pen < R.min(initial=np.inf, where=R != r_pen)
