"""Certificate for proofs/talli_optimal_vs_periodic.md (exact rational arithmetic).

For each instance below, all t_max^|S| timing policies are evaluated exactly:
* discounted: W_σ(s) = Σ_{Δ<σ(s)} γ^(Δ-1) m(s, Δ) + γ^(σ(s)-1) (1 - β)
  + γ^σ(s) Σ_s' (P^σ(s))_{s,s'} W_σ(s'), with m(s, Δ) = max_j (P^Δ)_{s,j}; the
  discount-optimal policies are those whose W_σ dominates every other W_τ in every state
  (one exists: an optimal stationary policy);
* long-run average reward per step from μ0: the Cesàro law of the per-step chain on
  (s, Δ) (exact closed classes, stationary laws and absorption probabilities).
Certified: every discount-optimal policy (so MPI's, which is checked to be one of them)
beats every periodic policy on the discounted value from μ0, and has a strictly smaller
long-run average reward than the best periodic policy.

    .venv/bin/python proofs/cert_talli_average.py
"""

from __future__ import annotations

import itertools
from fractions import Fraction as F

import numpy as np
from _exact import cesaro_law, frac_matrix, frac_vector, powers, require, solve

from goeformal.chains import MarkovSource
from goeformal.scheduling import SchedulingProblem, solve_mpi

#: (name, weights of P, μ0 weights, β, γ, t_max): found by checks/search.py "talli_average"
#: (the first, shrunk: python -m checks.minimal_examples talli_average) and by longer
#: searches at γ = 0.9 and γ = 0.99 (30000 random examples each, seeds not fixed; the
#: instances are fixed here and certified exactly).
INSTANCES = [
    ("ergodic 4-state, γ = 3/10", [[1, 0, 1, 0], [0, 1, 0, 1], [0, 1, 0, 0], [1, 0, 0, 0]],
     [0, 0, 0, 1], F(3, 5), F(3, 10), 3),
    ("ergodic 2-state, γ = 9/10", [[4, 5], [8, 5]], [0, 1], F(1, 2), F(9, 10), 3),
    ("ergodic 3-state, γ = 9/10", [[8, 4, 1], [1, 1, 6], [5, 4, 0]], [0, 0, 1],
     F(7, 10), F(9, 10), 3),
    ("ergodic 2-state, γ = 99/100 (goeformal's default)", [[8, 5], [4, 8]], [0, 1],
     F(1, 2), F(99, 100), 3),
]


def discounted_values(P, beta, gamma, sigma):
    S = len(P)
    Pk = powers(P, max(sigma))
    A = [[F(int(i == j)) for j in range(S)] for i in range(S)]
    r = []
    for s in range(S):
        k = sigma[s]
        r.append(sum(gamma ** (d - 1) * max(Pk[d][s]) for d in range(1, k))
                 + gamma ** (k - 1) * (1 - beta))
        for j in range(S):
            A[s][j] -= gamma**k * Pk[k][s][j]
    return solve(A, r)


def average_reward(P, mu0, beta, sigma):
    S = len(P)
    Pk = powers(P, max(sigma))
    idx = {(s, d): None for s in range(S) for d in range(1, sigma[s] + 1)}
    for i, key in enumerate(idx):
        idx[key] = i
    M = [[F(0)] * len(idx) for _ in idx]
    r = [F(0)] * len(idx)
    for (s, d), i in idx.items():
        if d < sigma[s]:
            r[i] = max(Pk[d][s])
            M[i][idx[(s, d + 1)]] = F(1)
        else:
            r[i] = 1 - beta
            for s2 in range(S):
                M[i][idx[(s2, 1)]] += Pk[d][s][s2]
    x0 = [F(0)] * len(idx)
    for s in range(S):
        x0[idx[(s, 1)]] = mu0[s]
    law = cesaro_law(M, x0)
    return sum(a * b for a, b in zip(law, r, strict=True))


def certify(name, W, w0, beta, gamma, t_max) -> None:
    P = frac_matrix(W)
    mu0 = frac_vector(w0)
    S = len(P)
    pols = list(itertools.product(range(1, t_max + 1), repeat=S))
    V = {s: discounted_values(P, beta, gamma, s) for s in pols}
    opt = [s for s in pols if all(V[s][i] >= V[t][i] for t in pols for i in range(S))]
    require(opt, "no dominating policy")
    start = {s: (1 - beta) + gamma * sum(a * b for a, b in zip(mu0, V[s], strict=True))
             for s in pols}
    avg = {s: average_reward(P, mu0, beta, s) for s in pols}
    periodic = [(T,) * S for T in range(1, t_max + 1)]
    best_pp = max(periodic, key=lambda s: avg[s])
    for s in opt:
        require(all(start[s] >= start[p] for p in periodic))  # discounted: Talli holds
        require(avg[s] < avg[best_pp], (s, avg[s], avg[best_pp]))  # average: it fails
    prob = SchedulingProblem(MarkovSource(np.array(P, dtype=float), np.array(mu0, dtype=float)),
                             beta=float(beta), gamma=float(gamma), t_max=t_max)
    mpi = tuple(int(v) for v in solve_mpi(prob).policy.sigma)
    require(mpi in opt, (mpi, opt))
    print(f"{name}, β = {beta}, t_max = {t_max}, μ0 = {[str(x) for x in mu0]}:")
    print(f"  discount-optimal σ = {opt} (MPI returns {mpi}); average reward "
          f"{[str(avg[s]) for s in opt]} = {[f'{float(avg[s]):.6f}' for s in opt]}")
    print(f"  best periodic T = {best_pp[0]}: average {avg[best_pp]} = {float(avg[best_pp]):.6f}"
          f"; discounted from μ0: optimal {float(start[opt[0]]):.6f} >= periodic "
          f"{max(float(start[p]) for p in periodic):.6f}")


def main() -> None:
    for inst in INSTANCES:
        certify(*inst)
    print("OK")


if __name__ == "__main__":
    main()
