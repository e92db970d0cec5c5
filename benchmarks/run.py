#!/usr/bin/env python
"""Benchmarks of goeformal against peer libraries (issue 7).

Items (each also checks that goeformal and the peers give the same answer):

1. Eve's smoothing on the paper chain (``|S| = 30``, ``T_max = 10``, ``β = 1``, ``θ = 32``
   inverse reading, MPI policy): :func:`goeformal.eavesdropping.smooth` against hmmlearn's
   ``CategoricalHMM.predict_proba`` (``implementation="log"`` and ``"scaling"``) and
   pomegranate's ``DenseHMM.predict_proba`` on the exact per-step HMM
   (:func:`~goeformal.eavesdropping.per_step_hmm`); and the whole leakage trace
   ``L_E(n; D = 5)`` (:func:`~goeformal.eavesdropping.leakage_trace`) against peers that
   must re-smooth every prefix.
2. Bob's MDP: :func:`goeformal.scheduling.solve_mpi` (default ``evaluation="epoch"``,
   with ``evaluation="step"``, textbook MPI, as a reference line) against mdptoolbox's
   ``PolicyIterationModified`` and quantecon's ``DiscreteDP.solve("modified_policy_
   iteration")``, dense and sparse inputs, ``|S| ∈ {30, 100, 300}``.
3. The finite game's LP: goeformal's explicit-matrix and compact LPs against nashpy's
   ``Game.linear_program`` and pygambit's ``lp_solve`` on the explicit payoff matrix, each
   run capped in a worker process (``timeout``) or refused by goeformal's size guard
   (``too big``).
4. End to end: ``goeformal reproduce --quick`` with ``--jobs 1`` and ``--jobs 2``.

Usage (from the repository root)::

    python benchmarks/run.py --out docs    # full run: docs/performance.md, docs/img/perf_*.png
    python benchmarks/run.py --quick       # smoke mode, tiny sizes, no end-to-end run

The JSON report goes to ``--json`` (default ``benchmarks/report.json``, or the git-ignored
``benchmarks/results/report_quick.json`` with ``--quick``). The exit status is 1 if any answer
check failed (timings never fail the run).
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
    game = TimingGame(src, horizon=task["horizon"], D=task["D"], beta=task["beta"], epsilon=task["epsilon"], t_max=T)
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


def profiles(cfg: dict[str, Any], e2e: bool) -> dict[str, Any]:
    from goeformal.chains import paper_chain
    from goeformal.eavesdropping import leakage_trace, smooth
    from goeformal.scheduling import SchedulingProblem, solve_mpi

    src, policy, model = _paper_setup()
    n = cfg["smooth_sizes"][-1]
    y = _pattern(src, policy, n, 0)
    nt = cfg["smooth_sizes"][len(cfg["smooth_sizes"]) // 2]
    yt = _pattern(src, policy, nt, 0)
    out = {
        f"smooth_{n}_steps": profile_top(lambda: smooth(model, y),
                                         keep=("(observe)", "(beliefs)", "(any)", "einsum")),
        f"leakage_trace_{nt}_steps": profile_top(lambda: leakage_trace(model, yt, cfg["D"])),
    }
    # solve_mpi at the largest and the smallest size (rows its paragraph on the page quotes)
    for S in (cfg["mpi_sizes"][-1], cfg["mpi_sizes"][0]):
        chain = paper_chain(S, 32, theta_reading="inverse")
        out[f"solve_mpi_{S}_states"] = profile_top(
            lambda chain=chain: solve_mpi(SchedulingProblem(chain, beta=1.0)), keep=MPI_PROFILE_KEEP)
    if e2e:
        from goeformal.cli import main as cli_main

        def reproduce() -> None:
            with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
                rc = cli_main(["reproduce", "--quick", "--out", tmp, "--jobs", "1", "--json"])
            if rc:
                raise RuntimeError(f"goeformal reproduce --quick failed with status {rc}")

        out["reproduce_quick_jobs1"] = profile_top(
            reproduce, 14, sort="cumtime_s", only="goeformal/",
            keep=("(run_episodes)", "(figure2_table)", "(_save)", "(recurrent_classes)",
                  "(_build)", "(beliefs)"))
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


# --------------------------------------------------------------------------- plots


def plot_all(rep: dict[str, Any], img: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    img.mkdir(parents=True, exist_ok=True)
    files = []
    styles = {"goeformal": ("k", "o-"), "hmmlearn-scaling": ("C0", "s-"),
              "hmmlearn-log": ("C1", "^-"), "pomegranate": ("C2", "v-"),
              "mdptoolbox-dense": ("C0", "s-"), "mdptoolbox-sparse": ("C0", "s--"),
              "quantecon-dense": ("C1", "^-"), "quantecon-sparse": ("C1", "^--"),
              "compact": ("k", "o-"), "explicit": ("C3", "D-"), "nashpy": ("C4", "s-"),
              "pygambit": ("C5", "^-"), "goeformal-step": ("0.45", "o:")}
    sm = rep.get("smoothing")
    if sm:
        fig = Figure(figsize=(11, 4.2), layout="constrained")
        ax1, ax2 = fig.subplots(1, 2)
        for name in ("goeformal", *PEERS_1):
            col, st = styles[name]
            ok = [c for c in sm["cases"] if c[name].get("status", "ok") == "ok"]
            ax1.plot([c["steps"] for c in ok], [c[name]["time_s"] for c in ok], st, color=col,
                     label=f"{name} (slope {sm['slopes'][name]:.2f})")
        ax1.set(xscale="log", yscale="log", xlabel="steps", ylabel="best wall time [s]",
                title="One smoothing pass (paper chain, 300-state per-step HMM)")
        ax1.legend(fontsize=8)
        tr = sm["traces"]
        xs = [t["steps"] for t in tr]
        ax2.plot(xs, [t["goeformal_time_s"] for t in tr], "o-", color="k",
                 label=f"goeformal leakage_trace (slope {sm['slopes']['goeformal-trace']:.2f})")
        pt = sm["peer_trace_case"]
        for name in PEERS_1:
            col, st = styles[name]
            ax2.plot(xs, [t["peers_extrapolated_s"][name] for t in tr], ":", color=col,
                     label=f"{name}: extrapolated from single passes")
            e = pt["peers"][name]
            ax2.plot([pt["steps"]], [e.get("all_n_measured_s", e["estimated_all_n_s"])],
                     st[0], color=col, ms=8,
                     label=f"{name}: {pt['steps']} steps, from measured prefixes")
        ax2.set(xscale="log", yscale="log", xlabel="steps", ylabel="wall time [s]",
                title=f"Leakage trace L_E(n; D={sm['setup']['D']}) for every n")
        ax2.legend(fontsize=7)
        fig.savefig(img / "perf_smoothing.png", dpi=120)
        files.append("perf_smoothing.png")
    mp = rep.get("mpi")
    if mp:
        fig = Figure(figsize=(6.5, 4.2), layout="constrained")
        ax = fig.subplots()
        xs = [c["n_states"] for c in mp["cases"]]
        for name in (*GOE_MPI, *PEERS_2):
            col, st = styles[name]
            ax.plot(xs, [c[name]["time_s"] for c in mp["cases"]], st, color=col,
                    label=GOE_MPI_LABELS.get(name, name))
        ax.set_xscale("log")
        ax.set_xticks(xs, [str(x) for x in xs])
        ax.minorticks_off()
        ax.set(yscale="log", xlabel="|S| (MDP has 10 |S| states)",
               ylabel="best wall time [s]",
               title=f"Modified policy iteration, γ = {mp['setup']['gamma']}, "
                     f"m = {mp['setup']['sweeps_m']}")
        ax.legend(fontsize=8)
        fig.savefig(img / "perf_mpi.png", dpi=120)
        files.append("perf_mpi.png")
    gm = rep.get("game")
    if gm:
        tmaxes = sorted({c["t_max"] for c in gm["cases"]})
        fig = Figure(figsize=(5.5 * len(tmaxes), 4.2), layout="constrained")
        axes = np.atleast_1d(fig.subplots(1, len(tmaxes)))
        for ax, T in zip(axes, tmaxes, strict=True):
            sel = [c for c in gm["cases"] if c["t_max"] == T]
            for name in GAME_METHODS:
                col, st = styles[name]
                ok = [c for c in sel if c[name].get("status") == "ok"]
                ax.plot([c["n_states"] for c in ok], [c[name]["time_s"] for c in ok], st,
                        color=col, label=name)
                bad = [c for c in sel if c[name].get("status") in ("timeout", "too big", "error")]
                for c in bad[:1]:
                    ax.plot([c["n_states"]], [gm["setup"]["cap_s"]], "x", color=col, ms=9)
                    ax.annotate(f"{name}: {c[name]['status']}",
                                (c["n_states"], gm["setup"]["cap_s"]), fontsize=7, color=col,
                                rotation=30)
            ax.axhline(gm["setup"]["cap_s"], color="0.6", ls="--", lw=0.8)
            ax.set(yscale="log", xlabel="|S|", ylabel="wall time from tables [s]",
                   title=f"Game LP, T_max = {T}, horizon {gm['setup']['horizon']}, "
                         f"D = {gm['setup']['D']}")
            ax.legend(fontsize=8)
        fig.savefig(img / "perf_game.png", dpi=120)
        files.append("perf_game.png")
    return files


# --------------------------------------------------------------------------- markdown


def _ms(t: float) -> str:
    return f"{t * 1e3:.1f} ms" if t < 1 else f"{t:.2f} s"


def _profile_table(rows: list[dict[str, Any]]) -> list[str]:
    out = ["| function | calls | own time | cumulative | own / total | cumulative / total |",
           "| --- | ---: | ---: | ---: | ---: | ---: |"]
    out += [f"| `{r['function']}` | {r['ncalls']} | {_ms(r['tottime_s'])} | "
            f"{_ms(r['cumtime_s'])} | {100 * r['share']:.0f} % | "
            f"{100 * r.get('cum_share', float('nan')):.0f} % |" for r in rows
            if not r.get("extra")]
    return out


def _cell(r: dict[str, Any], ratio: float | None = None) -> str:
    st = r.get("status", "ok")
    if st == "ok":
        return _ms(r["time_s"]) + (f" ({ratio:.1f}×)" if ratio is not None else "")
    if st.startswith("not run"):
        return "not run"
    return st


def _top_share(rows: list[dict[str, Any]], needle: str, key: str = "share") -> float:
    """Largest ``key`` share among the profile rows whose label contains ``needle``."""
    return max((r.get(key, 0.0) for r in rows if needle in r["function"]), default=0.0)


def _prof_row(rows: list[dict[str, Any]], needle: str) -> dict[str, Any] | None:
    """The profile row with the largest own time whose label contains ``needle``."""
    hits = [r for r in rows if needle in r["function"]]
    return max(hits, key=lambda r: r["tottime_s"]) if hits else None


def _us(t: float) -> str:
    return f"{t * 1e6:.0f} µs" if t < 1e-3 else _ms(t)


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %"


def _mpi_profile_paragraphs(mp: dict[str, Any], pr: dict[str, Any]) -> list[str]:
    """What limits ``solve_mpi``, from the profiles at the largest and smallest |S|."""
    s = mp["setup"]
    big, small = mp["cases"][-1], mp["cases"][0]
    kb, ks = (f"solve_mpi_{c['n_states']}_states" for c in (big, small))
    out: list[str] = []
    if kb not in pr:
        return out
    cs = "cum_share"
    rows = pr[kb]
    g, st = big["goeformal"], big["goeformal-step"]
    powers = _top_share(rows, "(matrix_powers)", cs)
    build = _top_share(rows, "(pull_rows)", cs)
    bell = _prof_row(rows, "(bellman)")
    sweeps = _prof_row(rows, "(_epoch_sweeps)")
    text = (f"What limits `solve_mpi` (profiles of `{kb}`"
            + (f" and `{ks}`" if ks in pr and ks != kb else "")
            + " below; shares of the profiled time, cumulative unless marked own): at "
            f"|S| = {big['n_states']}, building the problem is {_pct(powers + build)} "
            f"(`chains.matrix_powers`, the dense powers P^1..P^{s['t_max']}, {_pct(powers)}; "
            "`pull_rows`, stacking them"
            + (" and converting to CSR" if big["pull_rows"]["storage"] == "CSR" else "")
            + f", {_pct(build)})")
    if sweeps is not None:
        text += (f", the epoch evaluation `_epoch_sweeps` ({sweeps['ncalls']} calls, one per "
                 f"iteration but the last) {_pct(sweeps['cum_share'])} "
                 f"({_pct(sweeps['share'])} own: the "
                 "loop over ages that finds each state's next pull and discount, the m sweeps' "
                 "vector arithmetic, the closed-form V(s, Δ))")
    if bell is not None:
        text += (f" and the {bell['ncalls']} Bellman applications (`bellman`, one product "
                 f"with `pull_rows` each) {_pct(max(bell['cum_share'] - build, 0.0))}, not "
                 "counting the `pull_rows` build that the first one triggers")
    text += "."
    spmv = _prof_row(rows, "csr_matvec")
    if spmv is not None:
        disp = _top_share(rows, "(_matmul_dispatch)", cs)
        text += (f" Each iteration makes m = {s['sweeps_m']} products with the "
                 "|S|×|S| matrix P^σ (rows of `pull_rows` picked by σ) and one with "
                 "`pull_rows` to rebuild V(s, Δ) from W, plus the Bellman step's: "
                 f"{spmv['ncalls']} sparse matrix-vector products in all, whose C kernel "
                 f"`csr_matvec` is only {_pct(spmv['share'])} of the time, while scipy.sparse's "
                 f"Python dispatch around it (`_matmul_dispatch`, {_pct(disp)} with the "
                 f"kernel) adds {_pct(max(disp - spmv['share'], 0.0))}.")
        pick = _prof_row(rows, "(_major_index_fancy)")
        if pick is not None:
            text += (" Picking P^σ's rows out of the CSR `pull_rows`, once per iteration "
                     f"(scipy's `_major_index_fancy`), takes {_pct(pick['cum_share'])}.")
    top = next((r for r in rows if not r.get("extra")), None)
    if top is not None:
        text += (f" The largest own time is `{top['function']}`'s, {_pct(top['share'])} of "
                 "the total.")
    text += (f" Against the textbook variant: {g['iterations']} iterations instead of "
             f"{st['iterations']}, {_us(g['time_s'] / g['iterations'])} per iteration "
             "(benchmark time / iterations) instead "
             f"of {_us(st['time_s'] / st['iterations'])} (each textbook sweep is a product "
             "with the whole (|S|·T_max)-row `pull_rows`, each epoch sweep one with the "
             f"|S|-row P^σ), {st['time_s'] / g['time_s']:.1f}× faster overall.")
    out += [text, ""]
    if ks in pr and ks != kb:
        rows = pr[ks]
        sw = _prof_row(rows, "(_epoch_sweeps)")
        gs = small["goeformal"]
        dense = small["pull_rows"]["storage"] == "dense"
        text = (f"At |S| = {small['n_states']} the powers are "
                f"{_pct(small['powers_density'])} non-zero, "
                + (f"above the {_pct(s['sparse_density'])} threshold, so `pull_rows` stays a "
                   "dense array and its products are numpy `@`, which cProfile counts in the "
                   "caller's own time" if dense else
                   f"below the {_pct(s['sparse_density'])} threshold, so `pull_rows` is CSR")
                + f"; a whole iteration takes {_us(gs['time_s'] / gs['iterations'])}")
        if sw is not None:
            text += (f", and `_epoch_sweeps` is {_pct(sw['share'])} of the time on its own "
                     f"({_pct(sw['cum_share'])} cumulative)")
        text += (": at this size the cost is the number of numpy calls per iteration on "
                 f"small arrays (|S| = {small['n_states']} vectors, (|S|, T_max) tables), "
                 "not arithmetic.")
        out += [text, ""]
    return out


def render_markdown(rep: dict[str, Any], files: list[str]) -> str:
    m = rep["machine"]
    blas = "; ".join(f"{b['internal_api']} {b['version']} ({b['num_threads']} threads by "
                     f"default, {b['architecture']})" for b in m["blas_default"])
    cfg = rep["config"]
    L = ["# Performance", "",
         "<!-- generated by benchmarks/run.py from benchmarks/report.json: edit the script, "
         "not this file -->", "",
         "Benchmarks of goeformal's hot paths against peer libraries (issue 7). Every number "
         "below was measured in one run of", "",
         "```bash",
         "python benchmarks/run.py --out docs   # this page, docs/img/perf_*.png, "
         "benchmarks/report.json",
         "python benchmarks/run.py --quick      # smoke mode, tiny sizes "
         "(tests/test_benchmarks_smoke.py runs it and checks only that the answers agree)",
         "python benchmarks/run.py --render benchmarks/report.json --out docs   "
         "# re-render this page only",
         "```", "",
         f"which took {rep['run_time_s']:.0f} s"
         + (" (quick mode)" if cfg.get("quick") else "") + ". Times are wall times, the "
         f"best of up to {cfg['repeats']} runs (fewer once the runs of one case exceed "
         f"{cfg['budget_s']:g} s: the JSON report has the run counts); ratios compare "
         "numbers of the same run. The machine was shared with other jobs (load average "
         f"{m['loadavg_start'][0]:.1f} at the start, {rep['loadavg_end'][0]:.1f} at the "
         "end, on 2 cores), so absolute times move by tens of percent between runs.", "",
         "## Machine", "",
         f"- `nproc` = {m['nproc']}, CPU `{m['cpu_model']}`, {m['memory_gib']:.0f} GiB RAM; "
         f"Python {m['python']}; {m['platform']}",
         f"- numpy's BLAS (threadpoolctl): {blas}",
         f"- every library was limited to **{m['threads_used']} thread(s)** (threadpoolctl "
         "for BLAS, `torch.set_num_threads`, `OMP_NUM_THREADS`/`OPENBLAS_NUM_THREADS` for "
         "the game worker), the same for goeformal and the peers",
         "- versions: " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()), ""]
    L += ["## Targets", "", "| item | target | measured | met |", "| --- | --- | --- | --- |"]
    L += [f"| {t['item']} | {t['target']} | {t['measured'].replace('|', chr(92) + '|')} | "
          f"{'**met**' if t['met'] else '**not met**'} |" for t in rep["targets"]]
    L += [""]
    pr = rep.get("profiles") or {}
    sm = rep.get("smoothing")
    if sm:
        s = sm["setup"]
        L += ["## 1. Eve's smoothing", "",
              f"Paper chain (|S| = {s['n_states']}, θ = {s['theta']}, {s['theta_reading']} "
              f"reading), β = {s['beta']}, T_max = {s['t_max']}, Bob's MPI policy "
              f"σ = {s['policy_sigma']}. Pull patterns: `sample_path` + `pull_pattern` with "
              f"`numpy.random.default_rng([{s['seed']}, steps])`. The peers get the smallest "
              f"exact per-step HMM (`per_step_hmm`: |S|·T_max = {s['hmm_states']} hidden "
              "states): hmmlearn `CategoricalHMM(n_features=2)` with `startprob_`, "
              "`transmat_`, `emissionprob_` set and X of shape (n, 1); pomegranate `DenseHMM` "
              "in float64 (`torch.set_default_dtype(torch.float64)`, float64 tensors, "
              "`ends = 1`) and X of shape (1, n, 1). Their posteriors are summed over each "
              "source state's T_max hidden states and compared with "
              f"`smooth(model, pulls).posteriors`: max |difference| ≤ {POSTERIOR_ATOL:g} is "
              "required and holds for every case and peer. Building the models is outside "
              "the timings; the peers' input validation is inside.", "",
              "### One smoothing pass", "",
              "| steps | pulls | goeformal `smooth` | hmmlearn scaling | hmmlearn log | "
              "pomegranate | fastest peer / goeformal | max abs Δ posterior |",
              "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for c in sm["cases"]:
            diff = max(c[p]["max_abs_diff"] for p in c["ratios"])
            L.append(f"| {c['steps']} | {c['pulls']} | {_ms(c['goeformal']['time_s'])} | "
                     + " | ".join(_cell(c[p], c["ratios"].get(p)) for p in PEERS_1)
                     + f" | **{c['ratio_vs_fastest']:.1f}×** | {diff:.1e} |")
        notrun = sorted({c[p]["status"] for c in sm["cases"] for p in PEERS_1
                         if c[p].get("status", "ok") != "ok"})
        sl = sm["slopes"]
        pd = sm["pomegranate_default_threads"]
        c0 = sm["cases"][0]
        L += [""]
        if notrun:
            L += ["`not run`: pomegranate's `predict_proba` materialises the expected "
                  "transition counts of every step, steps × Z² float64 (Z = 300): 4.6 GB at "
                  "6 325 steps, 14.4 GB at 20 000 steps, where a first run of this benchmark "
                  "was OOM-killed at 23 GB resident. The benchmark does not run it when that "
                  f"estimate exceeds {POMEGRANATE_MAX_BYTES / 1e9:g} GB.", ""]
        L += ["Slope of log time against log steps (1 = linear), fitted over the cases "
              "each ran: " + ", ".join(f"{k} {v:.3f}" for k, v in sl.items()) + ".", "",
              f"pomegranate with torch's default {pd['torch_threads']} threads: "
              f"{_ms(pd['time_s'])} on {pd['steps']} steps (1 thread: "
              f"{_ms(c0['pomegranate']['time_s'])}).", ""]
        if f"smooth_{sm['cases'][-1]['steps']}_steps" in pr:
            rows = pr[f"smooth_{sm['cases'][-1]['steps']}_steps"]
            cs = "cum_share"
            L += [f"Where `smooth` spends its time ({sm['cases'][-1]['steps']} steps, profile "
                  "below, cumulative shares of the profiled time): `EveTracker.observe`, "
                  "the forward pass (a Python loop over steps, a few numpy calls each), "
                  f"{100 * _top_share(rows, '(observe)', cs):.0f} %, of which the two "
                  f"`np.any` calls {100 * _top_share(rows, '(any)', cs):.0f} % "
                  "(numpy's Python-level dispatch of `np.any` on a 30-element array); "
                  "`EveTracker.beliefs`, the backward pass, once, "
                  f"{100 * _top_share(rows, '(beliefs)', cs):.0f} %. The work per step is "
                  "O(1) numpy calls on 30-vectors (and one 30×30 product per pull), so the "
                  "cost is call overhead, linear in the steps; the peers do O(Z²) = 9·10⁴ "
                  "multiply-adds per step on the 300-state HMM (hmmlearn in C; pomegranate "
                  "in torch, with the steps × Z² tensor).", ""]
        pt = sm["peer_trace_case"]
        L += ["### Leakage trace L_E(n; D) for every n", "",
              f"`leakage_trace(model, pulls, D={s['D']})` streams through the pattern "
              "(`EveTracker`, memory bounded in D). A peer has no streaming smoother: for "
              "each n it re-smooths the prefix y(0..n) and takes the D+1 last rows "
              "(n ≥ 1: pomegranate cannot take a 1-step sequence; n = 0 is the prior). On "
              f"the {pt['steps']}-step case each peer ran every `stride`-th prefix; its "
              "total over all n is the sum of a straight-line fit of per-prefix time "
              "against n (stride 1: the measured total). Every prefix run was checked: its "
              f"leakage equals goeformal's to ≤ {LEAKAGE_ATOL:g}.", "",
              "| peer | stride | prefixes run | their time | all-n total | goeformal "
              "`leakage_trace` | peer / goeformal | max abs Δ L |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for p in PEERS_1:
            e = pt["peers"][p]
            tot = e.get("all_n_measured_s")
            tot_s = f"{_ms(tot)} (measured)" if tot else f"{_ms(e['estimated_all_n_s'])} (est.)"
            L.append(f"| {p} | {e['stride']} | {e['prefixes_measured']} | "
                     f"{_ms(e['measured_time_s'])} | {tot_s} | {_ms(pt['goeformal_time_s'])} | "
                     f"**{e['ratio_vs_goeformal']:.0f}×** | {e['max_abs_leakage_diff']:.1e} |")
        val = [(p, pt["peers"][p]) for p in PEERS_1
               if "estimate_from_every_10th_s" in pt["peers"][p]]
        L += [""]
        for p, e in val:
            est, meas = e["estimate_from_every_10th_s"], e["all_n_measured_s"]
            L += [f"Check of the estimate: {p} ran every prefix ({_ms(meas)}); the same fit "
                  f"from every 10th prefix alone gives {_ms(est)} "
                  f"({100 * (est / meas - 1):+.0f} %).", ""]
        tr0 = next((t for t in sm["traces"] if t["steps"] == pt["steps"]), None)
        L += ["Longer episodes: goeformal measured; the peers **extrapolated, not "
              "measured** (sum over n = 1..N of each peer's single-pass power law fitted "
              "to the table above; pomegranate could not even run one pass beyond "
              "its memory limit):", "",
              "| steps | goeformal `leakage_trace` | hmmlearn scaling (extrap.) | "
              "hmmlearn log (extrap.) | pomegranate (extrap.) | fastest / goeformal |",
              "| ---: | ---: | ---: | ---: | ---: | ---: |"]
        for t in sm["traces"]:
            L.append(f"| {t['steps']} | {_ms(t['goeformal_time_s'])} | "
                     + " | ".join(_ms(t["peers_extrapolated_s"][p]) for p in PEERS_1)
                     + f" | {t['ratio_vs_fastest_extrapolated']:.0f}× |")
        L += [""]
        if tr0 is not None:
            hs = pt["peers"]["hmmlearn-scaling"]
            L += [f"At {pt['steps']} steps this extrapolation gives "
                  f"{_ms(tr0['peers_extrapolated_s']['hmmlearn-scaling'])} for hmmlearn "
                  f"scaling, against {_ms(hs.get('all_n_measured_s', hs['estimated_all_n_s']))} "
                  "from its prefix runs.", ""]
        if "perf_smoothing.png" in files:
            L += ["![smoothing time against steps](img/perf_smoothing.png)", ""]
    mp = rep.get("mpi")
    if mp:
        s = mp["setup"]
        L += ["## 2. Modified policy iteration on Bob's MDP", "",
              f"`paper_chain(|S|, θ={s['theta']}, theta_reading=\"{s['theta_reading']}\")`, "
              f"β = {s['beta']}, γ = {s['gamma']}, T_max = {s['t_max']}. Every solver runs "
              f"MPI with m = {s['sweeps_m']} partial-evaluation sweeps per iteration and "
              "stops when "
              f"span(TV − V) < ε(1−γ)/γ, ε = {s['tol']:g}: goeformal "
              f"`solve_mpi(problem, tol=ε, m={s['sweeps_m']})` (the default, "
              "`evaluation=\"epoch\"`: each sweep advances the greedy policy by a whole pull "
              "epoch, `W ← c + γ^σ P^σ W` on the |S|-vector W = V(·, 1), then V(s, Δ) for "
              "every age in closed form from W; `proofs/mpi_epochs.md`) and, as a reference "
              "line, `solve_mpi(..., evaluation=\"step\")`, **goeformal (textbook MPI)**, "
              "whose sweeps apply the (s, Δ) policy operator one step, as the peers' do; "
              f"mdptoolbox `PolicyIterationModified(P, R, γ, epsilon=ε, max_iter="
              f"{s['sweeps_m']})` (its `max_iter` is the sweep count); quantecon "
              "`DiscreteDP(...).solve(\"modified_policy_iteration\", epsilon=ε, "
              f"k={s['sweeps_m']})`. The epoch sweeps follow different iterates from the "
              "textbook ones, so the iteration counts differ (table); the stopping rule and "
              "its ε-optimality certificate are the same. Both goeformal variants build "
              "Q_pull from "
              "`SchedulingProblem.pull_rows`, the powers P^1..P^T_max stacked as a "
              f"(|S|·T_max, |S|) matrix, CSR when under {100 * s['sparse_density']:.0f} % "
              "non-zero (the `pull_rows` column). The peers' "
              "MDP has 10·|S| states (s, Δ) and actions wait (0) / pull (1): wait goes to "
              "(s, Δ+1) with reward `map_reward[s, Δ-1]`; pull has reward 1 − β and goes to "
              "(s', 1) with probability (P^Δ)[s, s']. Wait is forbidden at Δ = T_max: there "
              "it loops to itself with reward min(all rewards) − 1 "
              f"(= {mp['cases'][0]['penalty_reward']:g} here), never optimal since every "
              "value is ≥ r_min/(1−γ). Dense: numpy arrays (quantecon: R of shape (N, 2), "
              "Q of shape (N, 2, N)); sparse: CSR without stored zeros (mdptoolbox: one "
              "matrix per action; quantecon: the state-action-pair form). Building the "
              "arrays is outside the timings; goeformal's times include building its "
              "`SchedulingProblem` (the matrix powers and `pull_rows`), the peers' their "
              "constructors (mdptoolbox validates P and R there). Checks: the textbook "
              "variant and every peer give goeformal's σ (first Δ with a pull); both "
              "goeformal variants converge with Bellman residual ‖TV − V‖ below the "
              f"certificate's bound (1+γ)ε/2 = {s['residual_bound']:.2g}.", "",
              "| \\|S\\| | MDP states | P^1..P^10 density | `pull_rows` | goeformal | "
              "goeformal (textbook MPI) | " + " | ".join(PEERS_2)
              + " | iterations: goeformal / textbook / peers | same σ | Bellman residual: "
              "goeformal / textbook |",
              "| ---: | ---: | ---: | --- | ---: | ---: | "
              + " | ".join("---:" for _ in PEERS_2) + " | --- | --- | --- |"]
        for c in mp["cases"]:
            g, st = c["goeformal"], c["goeformal-step"]
            peer_it = sorted({c[p]["iterations"] for p in PEERS_2})
            same = all(c[p]["same_sigma"] for p in (*PEERS_2, "goeformal-step"))
            L.append(f"| {c['n_states']} | {c['mdp_states']} | "
                     f"{100 * c['powers_density']:.0f} % | {c['pull_rows']['storage']} | "
                     f"{_ms(g['time_s'])} | {_ms(st['time_s'])} | "
                     + " | ".join(_ms(c[p]["time_s"]) for p in PEERS_2)
                     + f" | {g['iterations']} / {st['iterations']} / "
                     f"{'/'.join(map(str, peer_it))} | {'yes' if same else 'NO'} | "
                     f"{g['bellman_residual']:.1e} / {st['bellman_residual']:.1e} |")
        L += ["", "Peer time / goeformal time (> 1: goeformal faster), for each goeformal "
              "variant:", "",
              "| \\|S\\| | variant | " + " | ".join(PEERS_2) + " | fastest peer |",
              "| ---: | --- | " + " | ".join("---:" for _ in PEERS_2) + " | --- |"]
        for c in mp["cases"]:
            for key, sfx in (("goeformal", ""), ("goeformal-step", "_step")):
                rat = c[f"ratios{sfx}"]
                L.append(f"| {c['n_states']} | {GOE_MPI_LABELS[key]} | "
                         + " | ".join(f"{rat[p]:.2f}×" for p in PEERS_2)
                         + f" | **{c[f'ratio_vs_fastest{sfx}']:.2f}×** ({c['fastest_peer']}) |")
        L += [""]
        L += _mpi_profile_paragraphs(mp, pr)
        if "perf_mpi.png" in files:
            L += ["![MPI time against |S|](img/perf_mpi.png)", ""]
    gm = rep.get("game")
    if gm:
        s = gm["setup"]
        L += ["## 3. The game's LP", "",
              f"`TimingGame(MarkovSource(random_ergodic(|S|, {s['seed']} + |S|)), horizon="
              f"{s['horizon']}, D={s['D']}, beta={s['beta']}, epsilon={s['epsilon']}, t_max)` "
              "(the chains of `goeformal.game.scaling_study`), through goeformal.game's "
              "public API. `game_tables` once per case (the `tables` column); every "
              "method's time starts from the tables: `solve_compact(tables)`, "
              "`solve_explicit(tables)` (payoff matrix, Dantzig's LP on HiGHS, "
              "certificate), nashpy `Game(M).linear_program()` (two scipy `linprog` LPs) "
              "and pygambit `nash.lp_solve(Game.from_arrays(M, -M), rational=False)` on "
              "`M = payoff_matrix(tables).matrix` (building and converting M inside their "
              f"times). Each run is capped at {s['cap_s']:.0f} s in a worker process "
              "(`timeout`); `too big` is goeformal's own guard "
              "(`payoff_matrix(max_entries=DEFAULT_MAX_ENTRIES)`, 10⁷ entries; it applies to "
              "the explicit LP and to both peers, which need M); once a method fails at "
              "some |S|, larger |S| with the same T_max are `not run`. Values must agree with "
              f"the compact LP's to {VALUE_ATOL:g}.", "",
              "| \\|S\\| | T_max | Bob's policies | Eve's info sets | log10 entries of M | "
              "tables | compact | explicit | nashpy | pygambit | max abs Δ value |",
              "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for c in gm["cases"]:
            rats = c.get("ratios_vs_compact", {})
            cells = [_cell(c[mth], rats.get(mth)) for mth in GAME_METHODS]
            diff = c.get("max_abs_value_diff") if len(rats) else None
            L.append(f"| {c['n_states']} | {c['t_max']} | {c.get('n_policies', '')} | "
                     f"{c.get('n_observations', '')} | "
                     f"{c.get('explicit_entries_log10', float('nan')):.1f} | "
                     f"{_ms(c['tables_s']) if 'tables_s' in c else ''} | " + " | ".join(cells)
                     + f" | {'' if diff is None else f'{diff:.1e}'} |")
        L += ["", "Ratios in brackets: time / compact-LP time."]
        if gm.get("errors"):
            L += ["", "Errors raised by the peers: " + "; ".join(gm["errors"]) + "."]
        L += [""]
        if "perf_game.png" in files:
            L += ["![game LP time against |S|](img/perf_game.png)", ""]
    e2e = rep.get("e2e")
    if e2e:
        L += ["## 4. End to end", "",
              "`goeformal reproduce --quick --out DIR --jobs J --json`, each in a fresh "
              "subprocess (imports included) and a temporary directory, one run each:", "",
              "| --jobs | wall time | inside the command (`wall_time_s` of summary.json) |",
              "| ---: | ---: | ---: |"]
        for j in (1, 2):
            r = e2e[f"jobs{j}"]
            inner = r["internal_wall_s"]
            L.append(f"| {j} | {r['wall_s']:.1f} s | "
                     f"{'' if inner is None else f'{inner:.1f} s'} |")
        L += ["", f"jobs 1 / jobs 2 = {e2e['speedup']:.2f}; the CSV tables of the two runs "
              f"are {'byte-identical' if e2e['same_tables'] else 'DIFFERENT'} "
              f"({', '.join(e2e['csv_files'])})."]
        if "full_jobs2" in e2e:
            L += ["", f"Full run (`reproduce --jobs 2`, no `--quick`): "
                  f"{e2e['full_jobs2']['wall_s']:.1f} s."]
        rows = pr.get("reproduce_quick_jobs1")
        if rows:
            cs = "cum_share"
            L += ["", "Where the time goes (profile of `reproduce --quick --jobs 1` in-process, "
                  "below; cumulative shares of the profiled time, which cProfile inflates for "
                  "Python-heavy code): `run_episodes`, the only part `--jobs` spreads over "
                  f"workers, is {100 * _top_share(rows, '(run_episodes)', cs):.0f} %; the rest "
                  "runs in the parent process either way, among it `figure2_table` "
                  f"{100 * _top_share(rows, '(figure2_table)', cs):.0f} % and saving the "
                  f"figures {100 * _top_share(rows, '(_save)', cs):.0f} %. Across both parts, "
                  "`experiments._build` (Bob's MPI and best periodic schedules, "
                  f"`lru_cache`d per process) takes {100 * _top_share(rows, '(_build)', cs):.0f}"
                  " %, `chains.recurrent_classes` (one networkx graph per call, through "
                  f"`policy_metrics`) {100 * _top_share(rows, '(recurrent_classes)', cs):.0f} "
                  "%, and `EveTracker.beliefs` (ADE's leakage predictions and Eve) "
                  f"{100 * _top_share(rows, '(beliefs)', cs):.0f} %."]
        L += [""]
    elif rep.get("e2e_skipped"):
        L += ["## 4. End to end", "", "Not run in this mode.", ""]
    if rep.get("notes"):
        L += ["## Notes", "", *rep["notes"], ""]
    if pr:
        L += ["## Profiles (cProfile, one run each, top functions by own time)", ""]
        for name, rows in pr.items():
            L += [f"### `{name}`", "", *_profile_table(rows), ""]
    return "\n".join(L).rstrip() + "\n"


# --------------------------------------------------------------------------- main


NOTES = [
    "- The leakage-trace ratio is large by construction: goeformal updates Eve's beliefs "
    "online at O(D |S|²) per step, while a batch smoother must re-run on every prefix, "
    "quadratic in the episode length.",
    "- The game LP's peers and goeformal's explicit LP all work on the explicit payoff "
    "matrix, whose column count |S|^(Eve's information sets) explodes; the compact LP has "
    "one variable per Bob policy plus one per information set.",
    "- Timings never fail the run; `benchmarks/run.py` exits 1 only if an answer check "
    "fails (posteriors, leakage, σ, game values, identical end-to-end tables).",
]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke mode: tiny sizes, seconds")
    ap.add_argument("--out", type=Path, default=None,
                    help="write OUT/performance.md and OUT/img/perf_*.png (e.g. docs)")
    ap.add_argument("--json", type=Path, default=None, help="JSON report path")
    ap.add_argument("--only", default="smoothing,mpi,game,e2e",
                    help="comma-separated items to run (smoothing, mpi, game, e2e)")
    ap.add_argument("--e2e", action="store_true", help="run the end-to-end item in --quick too")
    ap.add_argument("--full-reproduce", action="store_true",
                    help="also time the full `goeformal reproduce --jobs 2` once")
    ap.add_argument("--threads", type=int, default=1, help="threads per library (default 1)")
    ap.add_argument("--cap", type=float, default=None, help="cap per game LP run [s]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--render", type=Path, default=None, metavar="REPORT",
                    help="only re-render --out from an existing JSON report")
    ap.add_argument("--_game-worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._game_worker:
        game_worker()
        return 0
    if args.render is not None:
        if args.out is None:
            ap.error("--render needs --out")
        rep = json.loads(args.render.read_text())
        rep["notes"] = NOTES
        files = plot_all(rep, args.out / "img")
        (args.out / "performance.md").write_text(render_markdown(rep, files))
        return 0
    from threadpoolctl import threadpool_limits

    cfg = dict(QUICK if args.quick else FULL)
    if args.cap is not None:
        cfg["cap_s"] = args.cap
    only = {s.strip() for s in args.only.split(",") if s.strip()}
    t_start = time.perf_counter()
    rep: dict[str, Any] = {"machine": machine_info(args.threads),
                           "config": {**cfg, "quick": args.quick, "seed": args.seed}}
    with threadpool_limits(limits=args.threads):
        if "smoothing" in only:
            print("1. smoothing", flush=True)
            rep["smoothing"] = bench_smoothing(cfg, args.seed, args.threads)
        if "mpi" in only:
            print("2. MPI", flush=True)
            rep["mpi"] = bench_mpi(cfg, tol=1e-10, m=20)
        if "game" in only:
            print("3. game LP", flush=True)
            rep["game"] = bench_game(cfg, args.seed, args.threads)
        if "e2e" in only and (not args.quick or args.e2e):
            print("4. end to end", flush=True)
            rep["e2e"] = bench_e2e(args.full_reproduce)
        else:
            rep["e2e_skipped"] = True
        if not args.no_profile and {"smoothing", "mpi"} <= only:
            rep["profiles"] = profiles(cfg, e2e="e2e" in rep)
    rep["targets"] = targets(rep)
    rep["notes"] = NOTES
    rep["loadavg_end"] = list(os.getloadavg())
    rep["run_time_s"] = time.perf_counter() - t_start
    checks = {k: rep[k]["agree"] for k in ("smoothing", "mpi", "game", "e2e") if k in rep}
    rep["answers_agree"] = checks
    json_path = args.json or (ROOT / "benchmarks" / "results" / "report_quick.json"
                              if args.quick else ROOT / "benchmarks" / "report.json")
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(rep, indent=1, default=_json_default) + "\n")
    if args.out is not None:
        files = plot_all(rep, args.out / "img")
        (args.out / "performance.md").write_text(render_markdown(rep, files))
    for t in rep["targets"]:
        print(f"[{'met' if t['met'] else 'NOT MET'}] {t['target']}: {t['measured']}")
    print(f"answers agree: {checks}; run time {rep['run_time_s']:.1f} s; report {json_path}")
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
