#!/usr/bin/env python
"""Measuring half of the benchmarks of goeformal against peer libraries (issue 7).

Items (each also checks that goeformal and the peers give the same answer):

1. ``smoothing``: Eve's smoothing on the paper chain (``|S| = 30``, ``T_max = 10``,
   ``β = 1``, ``θ = 32`` inverse reading, MPI policy): :func:`goeformal.eavesdropping.smooth`
   against hmmlearn's ``CategoricalHMM.predict_proba`` (``implementation="log"`` and
   ``"scaling"``) and pomegranate's ``DenseHMM.predict_proba`` on the exact per-step HMM
   (:func:`~goeformal.eavesdropping.per_step_hmm`); and the whole leakage trace
   ``L_E(n; D = 5)`` (:func:`~goeformal.eavesdropping.leakage_trace`) against peers that
   must re-smooth every prefix.
2. ``mpi``: Bob's MDP: :func:`goeformal.scheduling.solve_mpi` (default
   ``evaluation="epoch"``, with ``evaluation="step"``, textbook MPI, as a reference line)
   against mdptoolbox's ``PolicyIterationModified`` and quantecon's
   ``DiscreteDP.solve("modified_policy_iteration")``, dense and sparse inputs,
   ``|S| ∈ {30, 100, 300}``.
3. ``game``: the finite game's LP: goeformal's explicit-matrix and compact LPs against
   nashpy's ``Game.linear_program`` and pygambit's ``lp_solve`` on the explicit payoff
   matrix, each run capped in a worker process (``timeout``) or refused by goeformal's size
   guard (``too big``).
4. ``e2e``: end to end, ``goeformal reproduce --quick`` with ``--jobs 1`` and ``--jobs 2``.

This module only measures and writes the JSON report; ``benchmarks/render.py`` turns a
report into ``docs/performance.md`` and the plots, and ``benchmarks/run.py`` does both.
Usage (from the repository root)::

    python benchmarks/measure.py                 # every item -> benchmarks/report.json
    python benchmarks/measure.py --only mpi      # re-measure item 2, merged into the report
    python benchmarks/measure.py --quick         # smoke mode, tiny sizes

Every item measured records its provenance in the report (``provenance[item]``: UTC date,
git commit, whether goeformal/ or benchmarks/ had uncommitted changes, run time, load
average). With ``--only`` a subset of the items, the report at ``--json`` (when it exists)
keeps its other items and their provenance; the targets and ``answers_agree`` are
recomputed over the merged report. The exit status is 1 if any answer check failed
(timings never fail the run).
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import importlib.metadata
import io
import json
import math
import os
import platform
import pstats
import select
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent

#: Posterior agreement required of float64 peers (item 1).
POSTERIOR_ATOL = 1e-8
#: Agreement of leakage values recomputed from a peer's posteriors.
LEAKAGE_ATOL = 1e-7
#: Agreement of game values across LP solvers (their own tolerances are ~1e-7..1e-9).
VALUE_ATOL = 1e-6

FULL = {
    "smooth_sizes": [200, 632, 2000, 6325, 20000],
    "trace_case": 200,
    "trace_strides": {"hmmlearn-scaling": 1, "hmmlearn-log": 5, "pomegranate": 10},
    "D": 5,
    "mpi_sizes": [30, 100, 300],
    "game_states": [2, 3, 4, 5, 6, 7, 8],
    "game_tmax": [2, 3],
    "game_horizon": 3,
    "game_D": 1,
    "repeats": 5,
    "budget_s": 3.0,
    "cap_s": 60.0,
}
QUICK = {
    "smooth_sizes": [30, 60],
    "trace_case": 30,
    "trace_strides": {"hmmlearn-scaling": 1, "hmmlearn-log": 7, "pomegranate": 14},
    "D": 5,
    "mpi_sizes": [10, 20],
    "game_states": [2],
    "game_tmax": [2],
    "game_horizon": 3,
    "game_D": 1,
    "repeats": 1,
    "budget_s": 0.0,
    "cap_s": 30.0,
}
PEERS_1 = ("hmmlearn-scaling", "hmmlearn-log", "pomegranate")
PEERS_2 = ("mdptoolbox-dense", "mdptoolbox-sparse", "quantecon-dense", "quantecon-sparse")
GAME_METHODS = ("compact", "explicit", "nashpy", "pygambit")
#: pomegranate's ``predict_proba`` materialises the expected transitions of every step,
#: ``steps x Z x Z`` float64 (Z = |S| T_max = 300 hidden states): 14.4 GB at 20 000 steps,
#: where a first full run was OOM-killed at 23 GB RSS. It is not run above this estimate.
POMEGRANATE_MAX_BYTES = 2.0e9
#: A peer whose single pass took longer than this is not run on larger patterns.
SINGLE_PASS_CAP_S = 30.0


# --------------------------------------------------------------------------- helpers


def best_of(fn: Callable[[], Any], repeats: int, budget: float) -> tuple[Any, float, int]:
    """Run ``fn`` until ``repeats`` runs or ``budget`` seconds (at least once); return
    ``(last result, best wall time, runs)``."""
    times: list[float] = []
    start = time.perf_counter()
    out = None
    while True:
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        if len(times) >= repeats or time.perf_counter() - start >= budget:
            return out, min(times), len(times)


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence peers' warnings (hmmlearn's log(0), mdptoolbox's sparse comparisons)."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        yield


def _json_default(x: Any) -> Any:
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def loglog_slope(x: list[float], y: list[float]) -> float | None:
    if len(x) < 2:
        return None
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def profile_top(fn: Callable[[], Any], n: int = 10, *, sort: str = "tottime_s",
                only: str | None = None, keep: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """cProfile ``fn`` once: the ``n`` functions with the largest ``sort`` time (optionally
    only those whose label contains ``only``), plus rows whose label contains one of
    ``keep`` (flagged ``extra``). ``share`` and ``cum_share`` are of the total own time."""
    pr = cProfile.Profile()
    pr.enable()
    fn()
    pr.disable()
    st = pstats.Stats(pr)
    rows = []
    for (file, line, name), (cc, nc, tt, ct, _) in st.stats.items():  # type: ignore[attr-defined]
        short = file
        for marker in ("site-packages/", str(ROOT) + "/"):
            if marker in file:
                short = file.split(marker, 1)[1]
        label = f"{short}:{line}({name})" if line else name
        rows.append({"function": label, "ncalls": nc if nc == cc else f"{nc}/{cc}",
                     "tottime_s": tt, "cumtime_s": ct})
    total = sum(r["tottime_s"] for r in rows)
    rows = [{**r, "share": r["tottime_s"] / total if total else 0.0,
             "cum_share": r["cumtime_s"] / total if total else 0.0, "total_s": total}
            for r in rows]
    rows.sort(key=lambda r: r[sort], reverse=True)
    top = [r for r in rows if only is None or only in r["function"]][:n]
    extra = [{**r, "extra": True} for r in rows
             if r not in top and any(k in r["function"] for k in keep)]
    return top + extra


def machine_info(threads: int) -> dict[str, Any]:
    from threadpoolctl import threadpool_info

    cpu = "unknown"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    blas = [
        {k: d.get(k) for k in ("user_api", "internal_api", "version", "num_threads",
                               "threading_layer", "architecture")}
        for d in threadpool_info()
    ]
    versions = {}
    for pkg in ("goeformal", "numpy", "scipy", "torch", "pomegranate", "hmmlearn",
                "pymdptoolbox", "quantecon", "nashpy", "pygambit", "cvxpy", "highspy"):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = None
    mem = None
    with contextlib.suppress(OSError, ValueError, IndexError):
        mem = int(Path("/proc/meminfo").read_text().split()[1]) / 2**20
    return {
        "nproc": os.cpu_count(),
        "cpu_model": cpu,
        "memory_gib": mem,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "blas_default": blas,
        "threads_used": threads,
        "loadavg_start": list(os.getloadavg()),
        "versions": versions,
    }


# --------------------------------------------------------------------------- item 1


def _paper_setup() -> tuple[Any, Any, Any]:
    from goeformal.chains import paper_chain
    from goeformal.eavesdropping import EveModel
    from goeformal.scheduling import SchedulingProblem, solve_mpi

    src = paper_chain(30, 32, theta_reading="inverse")
    policy = solve_mpi(SchedulingProblem(src, beta=1.0)).policy
    return src, policy, EveModel(src, policy)


def _pattern(src: Any, policy: Any, n: int, seed: int) -> np.ndarray:
    from goeformal.chains import sample_path
    from goeformal.scheduling import pull_pattern

    rng = np.random.default_rng([seed, n])
    return pull_pattern(sample_path(src, n, rng), policy)


def _smoothing_peers(hmm: Any, torch: Any) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """Each peer maps a pull pattern to its posterior marginals over source states."""
    from hmmlearn.hmm import CategoricalHMM
    from pomegranate.distributions import Categorical
    from pomegranate.hmm import DenseHMM

    M = hmm.marginal_matrix()
    Z = hmm.start.size
    peers: dict[str, Callable[[np.ndarray], np.ndarray]] = {}
    for impl in ("scaling", "log"):
        m = CategoricalHMM(n_components=Z, n_features=2, implementation=impl,
                           init_params="", params="")
        m.startprob_ = hmm.start
        m.transmat_ = hmm.transition
        m.emissionprob_ = hmm.emission

        def run_hl(y: np.ndarray, m: Any = m) -> np.ndarray:
            with quiet():
                return m.predict_proba(y.astype(np.int64)[:, None]) @ M

        peers[f"hmmlearn-{impl}"] = run_hl
    f64 = torch.float64
    dists = [Categorical(torch.tensor(hmm.emission[z][None, :], dtype=f64)) for z in range(Z)]
    pm = DenseHMM(dists, edges=torch.tensor(hmm.transition, dtype=f64),
                  starts=torch.tensor(hmm.start, dtype=f64), ends=torch.ones(Z, dtype=f64))

    def run_pm(y: np.ndarray) -> np.ndarray:
        X = torch.tensor(y.astype(np.int64)[None, :, None])
        with torch.no_grad(), quiet():
            return pm.predict_proba(X)[0].numpy() @ M

    peers["pomegranate"] = run_pm
    return peers


def _peer_trace(peer: Callable[[np.ndarray], np.ndarray], y: np.ndarray, ns: list[int], D: int,
                H: float) -> tuple[dict[int, float], dict[int, float]]:
    """Leakage ``L_E(n; D)`` from a peer that re-smooths the prefix ``y(0..n)``."""
    from goeformal.eavesdropping import leakage_from_beliefs

    L, t = {}, {}
    for n in ns:
        t0 = time.perf_counter()
        post = peer(y[: n + 1])
        rows = post[[n - d for d in range(min(D, n) + 1)]]
        L[n] = leakage_from_beliefs(rows, H)
        t[n] = time.perf_counter() - t0
    return L, t


def _sum_power_law(c: float, p: float, N: int) -> float:
    m = np.arange(1, N + 1, dtype=float)
    return float(c * np.sum(m**p))


def bench_smoothing(cfg: dict[str, Any], seed: int, threads: int) -> dict[str, Any]:
    import torch

    from goeformal.eavesdropping import leakage_trace, per_step_hmm, smooth

    src, policy, model = _paper_setup()
    hmm = per_step_hmm(model)
    R, B = cfg["repeats"], cfg["budget_s"]
    old_dtype, old_threads = torch.get_default_dtype(), torch.get_num_threads()
    torch.set_default_dtype(torch.float64)
    torch.set_num_threads(threads)
    try:
        peers = _smoothing_peers(hmm, torch)
        cases = []
        stopped: dict[str, str] = {}
        for n in cfg["smooth_sizes"]:
            y = _pattern(src, policy, n, seed)
            ref, t_goe, k = best_of(lambda y=y: smooth(model, y).posteriors, R, B)
            case: dict[str, Any] = {"steps": n, "pulls": int(y.sum()),
                                    "goeformal": {"time_s": t_goe, "runs": k}}
            for name, peer in peers.items():
                need = n * hmm.start.size**2 * 8
                if name == "pomegranate" and need > POMEGRANATE_MAX_BYTES:
                    case[name] = {"status": f"not run: needs >= {need / 1e9:.1f} GB "
                                            "(steps x Z^2 float64 transition posteriors)"}
                    continue
                if name in stopped:
                    case[name] = {"status": stopped[name]}
                    continue
                post, t, k = best_of(lambda p=peer, y=y: p(y), R, B)
                diff = float(np.abs(post - ref).max())
                case[name] = {"status": "ok", "time_s": t, "runs": k, "max_abs_diff": diff,
                              "agree": bool(diff <= POSTERIOR_ATOL)}
                if t > SINGLE_PASS_CAP_S:
                    stopped[name] = f"not run: {t:.0f} s > {SINGLE_PASS_CAP_S:.0f} s at {n} steps"
            ran = [p for p in PEERS_1 if case[p]["status"] == "ok"]
            fastest = min(ran, key=lambda p: case[p]["time_s"])
            case["fastest_peer"] = fastest
            case["ratio_vs_fastest"] = case[fastest]["time_s"] / t_goe
            case["ratios"] = {p: case[p]["time_s"] / t_goe for p in ran}
            cases.append(case)
            print(f"  smooth {n:>6} steps: goeformal {t_goe * 1e3:8.2f} ms, "
                  + ", ".join(f"{p} " + (f"{case[p]['time_s'] * 1e3:9.2f} ms" if p in ran
                                         else "not run") for p in PEERS_1), flush=True)
        # the same peer with torch's default thread count, for the record (small case)
        torch.set_num_threads(old_threads)
        y0 = _pattern(src, policy, cfg["smooth_sizes"][0], seed)
        _, t_pm_default, k = best_of(lambda: peers["pomegranate"](y0), R, B)
        torch.set_num_threads(threads)
        pm_default = {"steps": cfg["smooth_sizes"][0], "torch_threads": old_threads,
                      "time_s": t_pm_default, "runs": k}

        # leakage trace: goeformal streams; peers re-smooth each prefix
        D = cfg["D"]
        traces = []
        goe_L: dict[int, np.ndarray] = {}
        for n in cfg["smooth_sizes"]:
            y = _pattern(src, policy, n, seed)
            tr, t, k = best_of(lambda y=y: leakage_trace(model, y, D), R, B)
            goe_L[n] = tr.leakage
            traces.append({"steps": n, "goeformal_time_s": t, "runs": k})
        N = cfg["trace_case"]
        y = _pattern(src, policy, N, seed)
        ref_L = leakage_trace(model, y, D).leakage
        H = model.mu_entropy
        peer_trace: dict[str, Any] = {}
        for name, peer in peers.items():
            stride = cfg["trace_strides"][name]
            ns = sorted(set(range(N - 1, 0, -stride)) | {1})  # n = 0: pomegranate needs 2 steps
            L, t = _peer_trace(peer, y, ns, D, H)
            diff = max(abs(L[n] - ref_L[n]) for n in ns)
            a_b = np.polyfit(np.array(ns, dtype=float), np.array([t[n] for n in ns]), 1)
            b, a = float(a_b[0]), float(a_b[1])
            est = (N - 1) * a + b * (N - 1) * N / 2  # sum over n = 1..N-1
            entry = {"stride": stride, "prefixes_measured": len(ns),
                     "measured_time_s": float(sum(t.values())), "estimated_all_n_s": est,
                     "fit_per_prefix": {"a_s": a, "b_s_per_step": b},
                     "max_abs_leakage_diff": float(diff), "agree": bool(diff <= LEAKAGE_ATOL)}
            if len(ns) == N - 1:
                entry["all_n_measured_s"] = float(sum(t.values()))
                # check of the estimate: the same fit from every 10th prefix only
                sub = ns[::10]
                b10, a10 = np.polyfit(np.array(sub, dtype=float), [t[n] for n in sub], 1)
                entry["estimate_from_every_10th_s"] = float(
                    (N - 1) * a10 + b10 * (N - 1) * N / 2)
            peer_trace[name] = entry
        t_goe_case = next(tr["goeformal_time_s"] for tr in traces if tr["steps"] == N) \
            if N in cfg["smooth_sizes"] else best_of(lambda: leakage_trace(model, y, D), R, B)[1]
        for name in PEERS_1:
            e = peer_trace[name]
            e["ratio_vs_goeformal"] = (e.get("all_n_measured_s", e["estimated_all_n_s"])
                                       / t_goe_case)
        fastest_tr = min(PEERS_1, key=lambda p: peer_trace[p].get(
            "all_n_measured_s", peer_trace[p]["estimated_all_n_s"]))
        # longer traces: extrapolated from the single-pass power laws of each peer
        slopes = {}
        fits = {}
        xs = [c["steps"] for c in cases]
        for name in ("goeformal", *PEERS_1):
            pts = [(c["steps"], c[name]["time_s"]) for c in cases
                   if c[name].get("status", "ok") == "ok"]
            p, logc = np.polyfit(np.log([a for a, _ in pts]), np.log([b for _, b in pts]), 1)
            slopes[name] = float(p)
            fits[name] = (float(math.exp(logc)), float(p))
        slopes["goeformal-trace"] = loglog_slope(xs, [t["goeformal_time_s"] for t in traces])
        for tr in traces:
            tr["peers_extrapolated_s"] = {
                name: _sum_power_law(*fits[name], tr["steps"]) for name in PEERS_1}
            best = min(tr["peers_extrapolated_s"].values())
            tr["ratio_vs_fastest_extrapolated"] = best / tr["goeformal_time_s"]
        return {
            "setup": {"n_states": 30, "t_max": model.t_max, "beta": 1.0, "theta": 32,
                      "theta_reading": "inverse", "policy_sigma": policy.sigma.tolist(),
                      "hmm_states": int(hmm.start.size), "D": D, "seed": seed},
            "cases": cases,
            "pomegranate_default_threads": pm_default,
            "traces": traces,
            "peer_trace_case": {"steps": N, "goeformal_time_s": t_goe_case,
                                "peers": peer_trace, "fastest_peer": fastest_tr,
                                "ratio_vs_fastest": peer_trace[fastest_tr]["ratio_vs_goeformal"],
                                "goeformal_leakage_checked": True},
            "slopes": slopes,
            "agree": all(c[p]["agree"] for c in cases for p in PEERS_1
                         if c[p]["status"] == "ok")
            and all(peer_trace[p]["agree"] for p in PEERS_1),
        }
    finally:
        torch.set_default_dtype(old_dtype)
        torch.set_num_threads(old_threads)


# --------------------------------------------------------------------------- item 2


def mdp_arrays(prob: Any, sparse: bool) -> tuple[list[Any], np.ndarray, float]:
    """Bob's ``(s, Δ)`` MDP as arrays: state ``i = s T + (Δ - 1)``, action 0 = wait,
    1 = pull. Wait is forbidden at ``Δ = T_max``: there it loops to itself with reward
    ``min(all rewards) - 1``, which is never optimal (every value is at least
    ``r_min / (1 - γ)``, so ``r_pen + γ V < V``). Returns ``([P_wait, P_pull], R, r_pen)``."""
    import scipy.sparse as sp

    S, T = prob.n_states, prob.t_max
    N = S * T
    idx = np.arange(N)
    age = idx % T  # Δ - 1
    R = np.empty((N, 2))
    R[:, 0] = prob.map_reward.ravel()
    R[:, 1] = 1.0 - prob.beta
    r_pen = float(min(R.min(), 1.0 - prob.beta)) - 1.0
    R[age == T - 1, 0] = r_pen
    wait_to = np.where(age < T - 1, idx + 1, idx)
    W = sp.csr_matrix((np.ones(N), (idx, wait_to)), shape=(N, N))
    rows = np.repeat(idx, S)
    cols = np.tile(np.arange(S) * T, N)
    vals = prob.powers[age + 1, idx // T].ravel()  # row s of P^Δ, into (s', 1)
    keep = vals > 0
    Pu = sp.csr_matrix((vals[keep], (rows[keep], cols[keep])), shape=(N, N))
    if sparse:
        return [W, Pu], R, r_pen
    return [W.toarray(), Pu.toarray()], R, r_pen


def _sigma_from_actions(actions: Any, S: int, T: int) -> tuple[np.ndarray, np.ndarray]:
    pull = np.asarray(actions).reshape(S, T).astype(bool)
    pull[:, -1] = True
    return pull.argmax(axis=1) + 1, pull


#: The goeformal variants of item 2: ``solve_mpi``'s default (partial evaluation over pull
#: epochs) and its textbook ``(s, Δ)`` policy-operator sweeps, a reference line.
GOE_MPI = {"goeformal": "epoch", "goeformal-step": "step"}
GOE_MPI_LABELS = {"goeformal": "goeformal", "goeformal-step": "goeformal (textbook MPI)"}


def bench_mpi(cfg: dict[str, Any], tol: float, m: int) -> dict[str, Any]:
    import mdptoolbox.mdp as mdptb
    import scipy.sparse as sp
    from quantecon.markov import DiscreteDP

    from goeformal.chains import paper_chain
    from goeformal.scheduling import DEFAULT_GAMMA, SPARSE_DENSITY, SchedulingProblem, solve_mpi

    R_, B = cfg["repeats"], cfg["budget_s"]
    beta, gamma = 1.0, DEFAULT_GAMMA
    # solve_mpi's certificate on convergence: ||T V - V|| < (1 + γ) tol / 2
    bound = (1.0 + gamma) * tol / 2.0
    cases = []
    for S in cfg["mpi_sizes"]:
        src = paper_chain(S, 32, theta_reading="inverse")
        prob = SchedulingProblem(src, beta=beta)
        T = prob.t_max
        N = S * T
        case: dict[str, Any] = {"n_states": S, "mdp_states": N}
        results = {}
        for key, ev in GOE_MPI.items():
            r, t, k = best_of(lambda src=src, ev=ev: solve_mpi(
                SchedulingProblem(src, beta=beta), tol=tol, m=m, evaluation=ev), R_, B)
            results[key] = r
            case[key] = {"time_s": t, "runs": k, "evaluation": ev, "iterations": r.iterations,
                         "converged": r.success, "bellman_residual": r.bellman_residual,
                         "residual_ok": bool(r.bellman_residual < bound)}
        res = results["goeformal"]
        _, goe_pull = _sigma_from_actions(res.pull, S, T)
        st = results["goeformal-step"]
        case["goeformal-step"].update(
            same_sigma=bool(np.array_equal(st.sigma, res.sigma)),
            same_decisions=bool(np.array_equal(_sigma_from_actions(st.pull, S, T)[1],
                                               goe_pull)),
            max_abs_value_diff=float(np.abs(st.values - res.values).max()))
        case["pull_rows"] = {"storage": "CSR" if sp.issparse(prob.pull_rows) else "dense",
                             "shape": list(prob.pull_rows.shape),
                             "nnz": int(prob.pull_rows.nnz if sp.issparse(prob.pull_rows)
                                        else np.count_nonzero(prob.pull_rows))}
        for sparse in (False, True):
            P, R, r_pen = mdp_arrays(prob, sparse)
            kind = "sparse" if sparse else "dense"

            def run_tb(P: Any = P, R: Any = R, gamma: float = prob.gamma) -> Any:
                with quiet():
                    solver = mdptb.PolicyIterationModified(P, R, gamma, epsilon=tol,
                                                           max_iter=m)
                    t0 = time.perf_counter()
                    solver.run()
                    solver.run_time = time.perf_counter() - t0
                return solver

            tb, t_tb, k = best_of(run_tb, R_, B)
            sig, pull = _sigma_from_actions(tb.policy, S, T)
            case[f"mdptoolbox-{kind}"] = {
                "time_s": t_tb, "run_only_s": tb.run_time, "runs": k, "iterations": tb.iter,
                "same_sigma": bool(np.array_equal(sig, res.sigma)),
                "same_decisions": bool(np.array_equal(pull, goe_pull)),
            }
            if sparse:
                # state-action-pair formulation with a sparse (2N, N) transition matrix
                s_idx = np.repeat(np.arange(N), 2)
                a_idx = np.tile([0, 1], N)
                Q = sp.vstack([P[0], P[1]], format="csr")[
                    np.stack([np.arange(N), N + np.arange(N)], axis=1).ravel()]
                args: tuple[Any, ...] = (R.ravel(), Q, prob.gamma, s_idx, a_idx)
            else:
                args = (R, np.stack([P[0], P[1]], axis=1), prob.gamma)

            def run_qe(args: tuple[Any, ...] = args) -> Any:
                with quiet():
                    ddp = DiscreteDP(*args)
                    return ddp.solve(method="modified_policy_iteration", epsilon=tol, k=m)

            qe, t_qe, k = best_of(run_qe, R_, B)
            sig, pull = _sigma_from_actions(qe.sigma, S, T)
            V = np.asarray(qe.v).reshape(S, T)
            case[f"quantecon-{kind}"] = {
                "time_s": t_qe, "runs": k, "iterations": int(qe.num_iter),
                "same_sigma": bool(np.array_equal(sig, res.sigma)),
                "same_decisions": bool(np.array_equal(pull, goe_pull)),
                "max_abs_value_diff": float(np.abs(V - res.values).max()),
            }
        case["penalty_reward"] = r_pen
        case["powers_density"] = float(np.count_nonzero(prob.powers[1:]) / prob.powers[1:].size)
        fastest = min(PEERS_2, key=lambda p: case[p]["time_s"])
        case["fastest_peer"] = fastest
        for key in GOE_MPI:
            sfx = "" if key == "goeformal" else "_step"
            t_key = case[key]["time_s"]
            case[f"ratios{sfx}"] = {p: case[p]["time_s"] / t_key for p in PEERS_2}
            case[f"ratio_vs_fastest{sfx}"] = case[fastest]["time_s"] / t_key
        cases.append(case)
        print(f"  mpi |S|={S:>4}: "
              + "".join(f"{k} {case[k]['time_s'] * 1e3:8.2f} ms ({case[k]['iterations']} it), "
                        for k in GOE_MPI)
              + ", ".join(f"{p} {case[p]['time_s'] * 1e3:9.2f} ms" for p in PEERS_2), flush=True)
    return {
        "setup": {"beta": beta, "theta": 32, "theta_reading": "inverse", "gamma": gamma,
                  "tol": tol, "sweeps_m": m, "t_max": 10, "residual_bound": bound,
                  "sparse_density": SPARSE_DENSITY, "variants": GOE_MPI},
        "cases": cases,
        "agree": all(c[p]["same_sigma"] for c in cases for p in (*PEERS_2, "goeformal-step"))
        and all(c[k]["converged"] and c[k]["residual_ok"] for c in cases for k in GOE_MPI),
    }


# --------------------------------------------------------------------------- item 3


def game_task(task: dict[str, Any]) -> dict[str, Any]:
    """One game solve (runs in the worker process)."""
    from goeformal.chains import MarkovSource, random_ergodic
    from goeformal.game import (
        TimingGame,
        game_tables,
        payoff_matrix,
        payoff_matrix_shape,
        solve_compact,
        solve_explicit,
    )

    S, T = task["n_states"], task["t_max"]
    src = MarkovSource(random_ergodic(S, task["seed"] + S))
    game = TimingGame(src, horizon=task["horizon"], D=task["D"], beta=task["beta"],
                      epsilon=task["epsilon"], t_max=T)
    out: dict[str, Any] = {}
    try:
        t0 = time.perf_counter()
        tab = game_tables(game)
        out["tables_s"] = time.perf_counter() - t0
        rows, _ = payoff_matrix_shape(tab)
        out.update(n_policies=rows, n_observations=tab.n_observations,
                   explicit_cols_log10=tab.n_observations * math.log10(S),
                   explicit_entries_log10=math.log10(rows) + tab.n_observations * math.log10(S))
        method = task["method"]
        t0 = time.perf_counter()
        if method == "compact":
            eq = solve_compact(tab)
            out.update(value=eq.value, certified=eq.certificate.passed)
        elif method == "explicit":
            eq = solve_explicit(tab)
            out.update(value=eq.value, certified=eq.certificate.passed)
        else:
            A = np.asarray(payoff_matrix(tab).matrix)
            out["matrix_s"] = time.perf_counter() - t0
            t1 = time.perf_counter()
            if method == "nashpy":
                import nashpy

                with quiet():
                    x, y = nashpy.Game(A).linear_program()
                out["solve_s"] = time.perf_counter() - t1
                out["value"] = float(x @ A @ y)
            elif method == "pygambit":
                import pygambit

                g = pygambit.Game.from_arrays(A, -A)
                out["convert_s"] = time.perf_counter() - t1
                t2 = time.perf_counter()
                res = pygambit.nash.lp_solve(g, rational=False)
                out["solve_s"] = time.perf_counter() - t2
                out["value"] = float(res.equilibria[0].payoff(next(iter(g.players))))
            else:
                raise ValueError(f"unknown method {method!r}")
        out["time_s"] = time.perf_counter() - t0
        out["status"] = "ok"
    except ValueError as exc:
        if "max_" not in str(exc):
            raise
        out.update(status="too big", message=str(exc))
    except MemoryError:
        out.update(status="out of memory")
    return out


def game_worker() -> None:
    """Read one JSON task per line on stdin, answer one JSON line on the original stdout
    (fd 1 is pointed at stderr so that solver banners cannot corrupt the answers)."""
    answers = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    for line in sys.stdin:
        task = json.loads(line)
        try:
            out = game_task(task)
        except Exception as exc:  # reported, not raised: the parent records it
            out = {"status": "error", "message": f"{type(exc).__name__}: {exc}"}
        answers.write(json.dumps(out) + "\n")
        answers.flush()


class Worker:
    """A worker process for capped runs; killed (by its own pid) and restarted on timeout."""

    def __init__(self, threads: int) -> None:
        self.proc: subprocess.Popen[str] | None = None
        env = dict(os.environ)
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            env[var] = str(threads)
        self.env = env

    def _start(self) -> subprocess.Popen[str]:
        if self.proc is None or self.proc.poll() is not None:
            self.proc = subprocess.Popen(
                [sys.executable, str(Path(__file__).resolve()), "--_game-worker"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                text=True, env=self.env, cwd=str(ROOT))
        return self.proc

    def run(self, task: dict[str, Any], cap: float) -> dict[str, Any]:
        proc = self._start()
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.write(json.dumps(task) + "\n")
        proc.stdin.flush()
        t0 = time.perf_counter()
        # the worker's own timings exclude its start-up; the cap covers the whole task
        ready, _, _ = select.select([proc.stdout], [], [], cap + 5.0)
        line = proc.stdout.readline() if ready else ""
        if not line:
            self.close()
            return {"status": "timeout" if ready == [] else "worker died",
                    "wall_s": time.perf_counter() - t0}
        out = json.loads(line)
        if out.get("status") == "ok" and out.get("time_s", 0.0) > cap:
            out = {**out, "status": "timeout"}  # finished, but over the cap
        return out

    def close(self) -> None:
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait()
            self.proc = None


def bench_game(cfg: dict[str, Any], seed: int, threads: int) -> dict[str, Any]:
    base = {"horizon": cfg["game_horizon"], "D": cfg["game_D"], "beta": 0.6, "epsilon": 0.5,
            "seed": seed}
    cap = cfg["cap_s"]
    worker = Worker(threads)
    cases = []
    errors: list[str] = []
    try:
        for T in cfg["game_tmax"]:
            stopped: dict[str, str] = {}
            for S in cfg["game_states"]:
                case: dict[str, Any] = {"n_states": S, "t_max": T}
                for method in GAME_METHODS:
                    if method in stopped:
                        case[method] = {"status": f"not run ({stopped[method]})"}
                        continue
                    r = worker.run({**base, "n_states": S, "t_max": T, "method": method}, cap)
                    case[method] = r
                    for key in ("n_policies", "n_observations", "explicit_entries_log10",
                                "tables_s"):
                        if key in r and key not in case:
                            case[key] = r[key]
                    if r["status"] != "ok":
                        stopped[method] = f"{r['status']} at |S|={S}"
                        if r.get("message") and r["status"] != "too big":
                            errors.append(f"{method} at |S|={S}, T_max={T}: {r['message']}")
                ok = {mth: case[mth]["value"] for mth in GAME_METHODS
                      if case[mth].get("status") == "ok"}
                if "compact" in ok:
                    v = ok["compact"]
                    case["value"] = v
                    case["max_abs_value_diff"] = max(abs(x - v) for x in ok.values())
                    case["agree"] = case["max_abs_value_diff"] <= VALUE_ATOL
                    t_c = case["compact"]["time_s"]
                    case["ratios_vs_compact"] = {
                        mth: case[mth]["time_s"] / t_c for mth in ok if mth != "compact"}
                else:
                    case["agree"] = False
                cases.append(case)
                print(f"  game |S|={S} T_max={T}: " + ", ".join(
                    f"{mth} " + (f"{case[mth]['time_s']:.3f} s" if case[mth].get("status") == "ok"
                                 else case[mth]["status"]) for mth in GAME_METHODS), flush=True)
    finally:
        worker.close()
    return {"setup": {**base, "cap_s": cap, "chain": "random_ergodic(|S|, seed + |S|)",
                      "max_entries_guard": "goeformal.game.DEFAULT_MAX_ENTRIES"},
            "cases": cases, "errors": errors, "agree": all(c["agree"] for c in cases)}


# --------------------------------------------------------------------------- item 4


def _goeformal_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("goeformal")
    if exe.exists():
        return [str(exe)]
    return [sys.executable, "-c", "import sys; from goeformal.cli import main; sys.exit(main())"]


def _reproduce(out: Path, jobs: int, quick: bool) -> tuple[float, dict[str, Any], int]:
    cmd = [*_goeformal_cmd(), "reproduce", *(["--quick"] if quick else []), "--out", str(out),
           "--jobs", str(jobs), "--json"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=str(out.parent))
    wall = time.perf_counter() - t0
    summary = json.loads((out / "summary.json").read_text()) if proc.returncode == 0 else {}
    return wall, summary, proc.returncode


def bench_e2e(full_reproduce: bool) -> dict[str, Any]:
    res: dict[str, Any] = {"command": "goeformal reproduce --quick --out DIR --jobs J --json"}
    with tempfile.TemporaryDirectory() as tmp:
        outs = {}
        for jobs in (1, 2):
            out = Path(tmp) / f"jobs{jobs}"
            wall, summary, rc = _reproduce(out, jobs, quick=True)
            outs[jobs] = out
            res[f"jobs{jobs}"] = {"wall_s": wall, "returncode": rc,
                                  "internal_wall_s": summary.get("wall_time_s")}
            print(f"  reproduce --quick --jobs {jobs}: {wall:.1f} s (rc {rc})", flush=True)
        csvs = sorted(p.name for p in outs[1].glob("*.csv"))
        same = bool(csvs) and all(
            (outs[1] / f).read_bytes() == (outs[2] / f).read_bytes() for f in csvs)
        res["csv_files"] = csvs
        res["same_tables"] = same
        res["speedup"] = res["jobs1"]["wall_s"] / res["jobs2"]["wall_s"]
        res["agree"] = same and res["jobs1"]["returncode"] == 0 == res["jobs2"]["returncode"]
        if full_reproduce:
            wall, summary, rc = _reproduce(Path(tmp) / "full", 2, quick=False)
            res["full_jobs2"] = {"wall_s": wall, "returncode": rc,
                                 "internal_wall_s": summary.get("wall_time_s")}
            print(f"  reproduce (full) --jobs 2: {wall:.1f} s (rc {rc})", flush=True)
    return res


# --------------------------------------------------------------------------- profiles


#: Profile rows of ``solve_mpi`` quoted by the page even when outside the top ten.
MPI_PROFILE_KEEP = ("(matrix_powers)", "(pull_rows)", "(_epoch_sweeps)", "(bellman)",
                    "(q_values)", "(_matmul_dispatch)", "csr_matvec", "(_major_index_fancy)")


#: The profiles each item owns (their keys in ``report["profiles"]``), so that re-measuring
#: an item also replaces its profiles.
PROFILE_PREFIXES = {"smoothing": ("smooth_", "leakage_trace_"), "mpi": ("solve_mpi_",),
                    "e2e": ("reproduce_",)}


def profiles(cfg: dict[str, Any], items: set[str]) -> dict[str, Any]:
    """cProfile runs of the hot paths of the ``items`` (smoothing, mpi, e2e) asked for."""
    from goeformal.chains import paper_chain
    from goeformal.eavesdropping import leakage_trace, smooth
    from goeformal.scheduling import SchedulingProblem, solve_mpi

    out: dict[str, Any] = {}
    if "smoothing" in items:
        src, policy, model = _paper_setup()
        n = cfg["smooth_sizes"][-1]
        y = _pattern(src, policy, n, 0)
        nt = cfg["smooth_sizes"][len(cfg["smooth_sizes"]) // 2]
        yt = _pattern(src, policy, nt, 0)
        out[f"smooth_{n}_steps"] = profile_top(
            lambda: smooth(model, y), keep=("(observe)", "(beliefs)", "(any)", "einsum"))
        out[f"leakage_trace_{nt}_steps"] = profile_top(
            lambda: leakage_trace(model, yt, cfg["D"]))
    if "mpi" in items:
        # solve_mpi at the largest and the smallest size (rows its paragraph quotes)
        for S in (cfg["mpi_sizes"][-1], cfg["mpi_sizes"][0]):
            chain = paper_chain(S, 32, theta_reading="inverse")
            out[f"solve_mpi_{S}_states"] = profile_top(
                lambda chain=chain: solve_mpi(SchedulingProblem(chain, beta=1.0)),
                keep=MPI_PROFILE_KEEP)
    if "e2e" in items:
        from goeformal.cli import main as cli_main

        def reproduce() -> None:
            with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
                rc = cli_main(["reproduce", "--quick", "--out", tmp, "--jobs", "1", "--json"])
            if rc:
                raise RuntimeError(f"goeformal reproduce --quick failed with status {rc}")

        out["reproduce_quick_jobs1"] = profile_top(
            reproduce, 14, sort="cumtime_s", only="goeformal/",
            keep=("(run_episodes)", "(figure2_table)", "(save_figure)", "(recurrent_classes)",
                  "(setting_baselines)", "(beliefs)"))
    return out


# --------------------------------------------------------------------------- targets


def _fastest_per_library(case: dict[str, Any]) -> list[str]:
    """The fastest of the dense / sparse runs of each MDP peer library in an item-2 case."""
    return [min((p for p in PEERS_2 if p.startswith(lib)), key=lambda p: case[p]["time_s"])
            for lib in ("mdptoolbox", "quantecon")]


def targets(rep: dict[str, Any]) -> list[dict[str, Any]]:
    out = []
    sm = rep.get("smoothing")
    if sm:
        worst = min(sm["cases"], key=lambda c: c["ratio_vs_fastest"])
        out.append({
            "item": "1", "target": "one smoothing pass >= 5x faster than the faster peer",
            "measured": ", ".join(f"{c['steps']}: {c['ratio_vs_fastest']:.1f}x vs "
                                  f"{c['fastest_peer']}" for c in sm["cases"]),
            "met": worst["ratio_vs_fastest"] >= 5.0})
        pt = sm["peer_trace_case"]
        out.append({
            "item": "1", "target": f"leakage trace (every n, D={sm['setup']['D']}) >= 50x faster",
            "measured": f"{pt['steps']} steps: {pt['ratio_vs_fastest']:.0f}x vs "
                        f"{pt['fastest_peer']} (peer total from measured prefixes)",
            "met": pt["ratio_vs_fastest"] >= 50.0})
        s1, s2 = sm["slopes"]["goeformal"], sm["slopes"]["goeformal-trace"]
        out.append({
            "item": "1", "target": "cost linear in steps (log-log slope <= 1.1)",
            "measured": f"smooth slope {s1:.3f}, leakage trace slope {s2:.3f}",
            "met": s1 <= 1.1 and s2 <= 1.1})
    mp = rep.get("mpi")
    if mp:
        out.append({
            "item": "2", "target": "solve_mpi faster than mdptoolbox and quantecon (the "
                                  "fastest variant of each)",
            "measured": ", ".join(
                f"|S|={c['n_states']}: " + ", ".join(
                    f"{c['ratios'][p]:.2f}x vs {p}" for p in _fastest_per_library(c))
                for c in mp["cases"]),
            "met": all(c["ratio_vs_fastest"] > 1.0 for c in mp["cases"])})
    return out


# --------------------------------------------------------------------------- the report


#: The items, in the order they run and appear in the report.
ITEMS = ("smoothing", "mpi", "game", "e2e")


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], capture_output=True, text=True, cwd=str(ROOT),
                             timeout=30, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip()


def provenance(run_time_s: float, quick: bool) -> dict[str, Any]:
    """When, with which code and under which load an item was measured."""
    status = _git("status", "--porcelain", "--", "goeformal", "benchmarks")
    return {
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
        "commit": _git("rev-parse", "--short=7", "HEAD"),
        "uncommitted_changes": None if status is None else bool(status),
        "run_time_s": run_time_s,
        "loadavg_end": list(os.getloadavg()),
        "quick": quick,
    }


def parse_items(only: str) -> set[str]:
    items = {s.strip() for s in only.split(",") if s.strip()}
    unknown = items - set(ITEMS)
    if unknown:
        raise SystemExit(f"--only: unknown item(s) {sorted(unknown)}; choose from {ITEMS}")
    return items


def measure(*, quick: bool = False, only: set[str] | frozenset[str] = frozenset(ITEMS),
            e2e_in_quick: bool = False, full_reproduce: bool = False, threads: int = 1,
            cap: float | None = None, seed: int = 0, profile: bool = True,
            base: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run the ``only`` items and return the report; ``base`` (an earlier report) keeps
    the items not run, with their provenance and profiles."""
    from threadpoolctl import threadpool_limits

    cfg = dict(QUICK if quick else FULL)
    if cap is not None:
        cfg["cap_s"] = cap
    run = [k for k in ITEMS if k in only and (k != "e2e" or not quick or e2e_in_quick)]
    rep: dict[str, Any] = json.loads(json.dumps(base)) if base else {}
    if base and rep.get("config", {}).get("quick", False) != quick:
        raise SystemExit("the report to merge into was measured in another mode "
                         "(--quick or not): use a fresh --json path")
    rep.setdefault("provenance", {})
    rep["machine"] = machine_info(threads)
    rep["config"] = {**cfg, "quick": quick, "seed": seed}
    t_start = time.perf_counter()
    benches: dict[str, Callable[[], dict[str, Any]]] = {
        "smoothing": lambda: bench_smoothing(cfg, seed, threads),
        "mpi": lambda: bench_mpi(cfg, tol=1e-10, m=20),
        "game": lambda: bench_game(cfg, seed, threads),
        "e2e": lambda: bench_e2e(full_reproduce),
    }
    titles = {"smoothing": "1. smoothing", "mpi": "2. MPI", "game": "3. game LP",
              "e2e": "4. end to end"}
    with threadpool_limits(limits=threads):
        for key in run:
            print(titles[key], flush=True)
            t0 = time.perf_counter()
            rep[key] = benches[key]()
            if key == "e2e":
                rep.pop("e2e_skipped", None)
            rep["provenance"][key] = provenance(time.perf_counter() - t0, quick)
        if "e2e" not in run and "e2e" not in rep:
            rep["e2e_skipped"] = True
        if profile:
            prof_items = {k for k in run if k in PROFILE_PREFIXES}
            if prof_items:
                old = {k: v for k, v in (rep.get("profiles") or {}).items()
                       if not any(k.startswith(p) for i in prof_items
                                  for p in PROFILE_PREFIXES[i])}
                new = {**old, **profiles(cfg, prof_items)}
                # in the order of the items (then any other), whichever run made them
                rank = {p: i for i, k in enumerate(PROFILE_PREFIXES)
                        for p in PROFILE_PREFIXES[k]}
                rep["profiles"] = dict(sorted(new.items(), key=lambda kv: min(
                    (r for p, r in rank.items() if kv[0].startswith(p)), default=len(rank))))
    rep["targets"] = targets(rep)
    rep["loadavg_end"] = list(os.getloadavg())
    rep["run_time_s"] = time.perf_counter() - t_start
    rep["answers_agree"] = {k: rep[k]["agree"] for k in ITEMS if k in rep}
    return rep


def default_json(quick: bool) -> Path:
    return (ROOT / "benchmarks" / "results" / "report_quick.json" if quick
            else ROOT / "benchmarks" / "report.json")


def write_report(rep: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(rep, indent=1, default=_json_default) + "\n")
    tmp.replace(path)


def add_measure_arguments(ap: argparse.ArgumentParser) -> None:
    """The measuring options (shared with ``benchmarks/run.py``)."""
    ap.add_argument("--quick", action="store_true", help="smoke mode: tiny sizes, seconds")
    ap.add_argument("--json", type=Path, default=None,
                    help="JSON report path (default benchmarks/report.json, or the git-ignored "
                         "benchmarks/results/report_quick.json with --quick)")
    ap.add_argument("--only", default=",".join(ITEMS),
                    help="comma-separated items to run (smoothing, mpi, game, e2e); a subset "
                         "is merged into the existing report at --json")
    ap.add_argument("--e2e", action="store_true", help="run the end-to-end item in --quick too")
    ap.add_argument("--full-reproduce", action="store_true",
                    help="also time the full `goeformal reproduce --jobs 2` once")
    ap.add_argument("--threads", type=int, default=1, help="threads per library (default 1)")
    ap.add_argument("--cap", type=float, default=None, help="cap per game LP run [s]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--_game-worker", action="store_true", help=argparse.SUPPRESS)


def run_measure(args: argparse.Namespace) -> tuple[dict[str, Any], Path]:
    """Measure what ``args`` asks for, write the report; return it and its path."""
    only = parse_items(args.only)
    path = args.json or default_json(args.quick)
    base = None
    if only != set(ITEMS) and path.exists():
        base = json.loads(path.read_text())
        print(f"merging {sorted(only)} into {path}", flush=True)
    rep = measure(quick=args.quick, only=only, e2e_in_quick=args.e2e,
                  full_reproduce=args.full_reproduce, threads=args.threads, cap=args.cap,
                  seed=args.seed, profile=not args.no_profile, base=base)
    write_report(rep, path)
    return rep, path


def summarise(rep: dict[str, Any], path: Path) -> int:
    """Print the targets and the answer checks; the exit status (1 if an answer differs)."""
    for t in rep["targets"]:
        print(f"[{'met' if t['met'] else 'NOT MET'}] {t['target']}: {t['measured']}")
    checks = rep["answers_agree"]
    print(f"answers agree: {checks}; run time {rep['run_time_s']:.1f} s; report {path}")
    return 0 if all(checks.values()) else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_measure_arguments(ap)
    args = ap.parse_args(argv)
    if args._game_worker:
        game_worker()
        return 0
    rep, path = run_measure(args)
    return summarise(rep, path)


if __name__ == "__main__":
    sys.exit(main())
