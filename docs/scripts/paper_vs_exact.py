"""How far is the paper's smoother (smoother="paper") from the exact one?

Regenerates the numbers of docs/errata.md, subsection "How far apart the paper and exact
smoothers are (measured)" (the paper smoother of items 3 and 4; it follows item 4):

    .venv/bin/python docs/scripts/paper_vs_exact.py            # defaults below
    .venv/bin/python docs/scripts/paper_vs_exact.py --cases 500 --seed 2025

Part A (tiny random cases, reference = brute-force enumeration of all state paths):
case i uses numpy.random.default_rng([seed, i]); |S| uniform in 2..5, t_max uniform in
2..4, σ(s) uniform in 1..t_max, P = random_ergodic(|S|, rng, density=0.6),
μ0 ~ Dirichlet(1), n uniform in 1..8 subject to |S|^(n+1) <= 20000, the pull pattern
sampled from the model (sample_path + pull_pattern). At every step m = 0..n Eve's
beliefs φ_E(m; d), d = 0..min(D, m), D = 5, are compared with the brute-force posteriors
of the prefix y(0..m), and L_E(m; D) with the brute-force leakage.

Part B (the paper chain, reference = exact smoother): paper_chain(30, 32,
theta_reading="inverse"), β = 1, policy of solve_mpi(SchedulingProblem(src, beta=1.0)),
D = 5, 200-step episodes with s(0) ~ μ (the default μ0) sampled from
default_rng(episode seed). The exact smoother on these episodes is itself checked against
the per-step HMM forward-backward on every prefix (printed as a sanity line).
"""

from __future__ import annotations

import argparse

import numpy as np

from goeformal.chains import MarkovSource, paper_chain, random_ergodic, sample_path
from goeformal.eavesdropping import (
    EveModel,
    EveTracker,
    brute_force_posteriors,
    leakage_from_beliefs,
    per_step_forward_backward,
    per_step_hmm,
)
from goeformal.scheduling import SchedulingProblem, TimingPolicy, pull_pattern, solve_mpi

D = 5


def tv(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return 0.5 * np.abs(p - q).sum(axis=-1)


def kind_of(y: np.ndarray, j: int) -> str:
    """Where step j sits in the prefix y: at a pull, between two pulls, after the last."""
    if y[j]:
        return "pull epoch"
    return "after last pull" if not y[j:].any() else "between pulls"


def tiny_case(seed: int, i: int) -> tuple[EveModel, np.ndarray]:
    rng = np.random.default_rng([seed, i])
    S = int(rng.integers(2, 6))
    T = int(rng.integers(2, 5))
    n_max = max(n for n in range(1, 9) if S ** (n + 1) <= 20_000)
    n = int(rng.integers(1, n_max + 1))
    src = MarkovSource(random_ergodic(S, rng, density=0.6), rng.dirichlet(np.ones(S)))
    pol = TimingPolicy(rng.integers(1, T + 1, size=S), T)
    return EveModel(src, pol), pull_pattern(sample_path(src, n + 1, rng), pol)


def part_a(n_cases: int, seed: int) -> None:
    tvs: dict[str, list[float]] = {"pull epoch": [], "between pulls": [], "after last pull": []}
    dleak: list[float] = []
    signed: list[float] = []
    worst = (0.0, -1, 0.0)  # (|dL|, case, H(mu))
    exact_err = 0.0
    cases_differ = 0
    for i in range(n_cases):
        model, y = tiny_case(seed, i)
        ex_t, pa_t = EveTracker(model, D), EveTracker(model, D, smoother="paper")
        H = model.mu_entropy
        differ = False
        for m in range(y.size):
            if m > 0:
                ex_t.observe(bool(y[m]))
                pa_t.observe(bool(y[m]))
            bf = brute_force_posteriors(model, y[: m + 1])
            rows = bf[[m - d for d in range(min(D, m) + 1)]]
            pa, ex = pa_t.beliefs(), ex_t.beliefs()
            exact_err = max(exact_err, float(np.abs(ex - rows).max()))
            t = tv(pa, rows)
            for d, v in enumerate(t):
                tvs[kind_of(y[: m + 1], m - d)].append(float(v))
            delta = leakage_from_beliefs(pa, H) - leakage_from_beliefs(rows, H)
            dleak.append(abs(delta))
            signed.append(delta)
            if abs(delta) > worst[0]:
                worst = (abs(delta), i, H)
            differ |= bool(t.max() > 1e-9)
        cases_differ += differ
    all_tv = np.concatenate([np.asarray(v) for v in tvs.values()])
    dl = np.asarray(dleak)
    print(f"## Part A: {n_cases} tiny random cases, seed {seed}, D = {D}")
    print(f"max |exact - brute force| over all beliefs: {exact_err:.1e}")
    print(f"cases where the paper's beliefs differ (TV > 1e-9) somewhere: {cases_differ}")
    print("| rows | count | mean TV | max TV | share TV > 1e-9 |")
    print("|---|---|---|---|---|")
    for name, v in [("all", all_tv)] + [(k, np.asarray(x)) for k, x in tvs.items()]:
        print(f"| {name} | {v.size} | {v.mean():.4f} | {v.max():.4f} | {np.mean(v > 1e-9):.3f} |")
    print(
        f"|L_paper - L_exact| over {dl.size} (case, step) pairs: mean {dl.mean():.4f}, "
        f"max {dl.max():.4f}, share > 1e-9 {np.mean(dl > 1e-9):.3f}; "
        f"mean signed L_paper - L_exact {np.mean(signed):+.4f}"
    )
    print(f"largest |dL| in case {worst[1]}, where H(mu) = {worst[2]:.3f} bits")


def part_b(seeds: list[int], n_steps: int) -> None:
    src = paper_chain(30, 32, theta_reading="inverse")
    pol = solve_mpi(SchedulingProblem(src, beta=1.0)).policy
    model = EveModel(src, pol)
    hmm = per_step_hmm(model)
    print(f"\n## Part B: paper chain, theta=32 inverse, beta=1, MPI, D={D}, {n_steps} steps")
    print(
        "| episode seed | mean TV | max TV | mean dL | max dL | mean L exact | mean L paper "
        "| guess acc exact | guess acc paper |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    agg_tv: list[np.ndarray] = []
    agg_dl: list[np.ndarray] = []
    agg_signed: list[float] = []
    check = 0.0
    for sd in seeds:
        path = sample_path(src, n_steps, np.random.default_rng(sd))
        y = pull_pattern(path, pol)
        ex_t, pa_t = EveTracker(model, D), EveTracker(model, D, smoother="paper")
        tvs, dls, le, lp = [], [], [], []
        g_ex = np.full(n_steps, -1)
        g_pa = np.full(n_steps, -1)
        for m in range(n_steps):
            if m > 0:
                ex_t.observe(bool(y[m]))
                pa_t.observe(bool(y[m]))
            ex, pa = ex_t.beliefs(), pa_t.beliefs()
            if sd == seeds[0]:
                ref = per_step_forward_backward(hmm, y[: m + 1])[0]
                ref = ref[[m - d for d in range(min(D, m) + 1)]]
                check = max(check, float(np.abs(ex - ref).max()))
            tvs.append(tv(pa, ex))
            le.append(leakage_from_beliefs(ex, model.mu_entropy))
            lp.append(leakage_from_beliefs(pa, model.mu_entropy))
            dls.append(abs(le[-1] - lp[-1]))
            if m >= D:
                g_ex[m - D] = int(np.argmax(ex[D]))
                g_pa[m - D] = int(np.argmax(pa[D]))
        t = np.concatenate(tvs)
        dl = np.asarray(dls)
        agg_tv.append(t)
        agg_dl.append(dl)
        agg_signed.extend(np.subtract(lp, le).tolist())
        acc_ex = np.mean(g_ex[: n_steps - D] == path[: n_steps - D])
        acc_pa = np.mean(g_pa[: n_steps - D] == path[: n_steps - D])
        print(
            f"| {sd} | {t.mean():.4f} | {t.max():.4f} | {dl.mean():.4f} | {dl.max():.4f} "
            f"| {np.mean(le):.4f} | {np.mean(lp):.4f} | {acc_ex:.3f} | {acc_pa:.3f} |"
        )
    t, dl = np.concatenate(agg_tv), np.concatenate(agg_dl)
    print(
        f"| all {len(seeds)} | {t.mean():.4f} | {t.max():.4f} | {dl.mean():.4f} "
        f"| {dl.max():.4f} | | | | |"
    )
    print(
        f"mean signed L_paper - L_exact over all steps: {np.mean(agg_signed):+.4f}; "
        f"share of steps with L_paper > L_exact + 1e-9: "
        f"{np.mean(np.asarray(agg_signed) > 1e-9):.3f}, "
        f"with L_paper < L_exact - 1e-9: {np.mean(np.asarray(agg_signed) < -1e-9):.3f}"
    )
    print(f"sanity: max |exact - per-step HMM| on episode {seeds[0]}, every prefix: {check:.1e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=500)
    ap.add_argument("--seed", type=int, default=2025)
    ap.add_argument("--episodes", type=int, nargs="*", default=[2025, *range(10)])
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args()
    part_a(args.cases, args.seed)
    part_b(args.episodes, args.steps)


if __name__ == "__main__":
    main()
