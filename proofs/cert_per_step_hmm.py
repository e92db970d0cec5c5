"""Certificate for proofs/per_step_hmm.md (exact rational arithmetic).

On a 3-state chain with a zero transition, σ = (1, 3, 2), T_max = 3: the per-step HMM on
z = (s, c) built from the definition reproduces the joint law of (states, pulls) for every
state path of length up to 6, exactly; goeformal's per_step_hmm is that HMM, and its
forward–backward posteriors equal the exact enumeration.

    .venv/bin/python proofs/cert_per_step_hmm.py
"""

from __future__ import annotations

import itertools
from fractions import Fraction as F

import numpy as np
from _exact import (
    frac_matrix,
    frac_vector,
    max_abs_diff,
    path_probability,
    posteriors,
    pulls_of_path,
    require,
)

from goeformal.chains import MarkovSource
from goeformal.eavesdropping import (
    EveModel,
    per_step_forward_backward,
    per_step_hmm,
)
from goeformal.scheduling import TimingPolicy

P = frac_matrix([[1, 2, 0], [3, 1, 1], [1, 0, 2]])
MU0 = frac_vector([1, 2, 1])
SIGMA = (1, 3, 2)
T = 3
S = 3
N_MAX = 5  # paths of length up to 6


def hmm_exact():
    """A((x, c), (x', c')) = P(x, x') [c' = g(x, c)], g(x, 0) = σ(x) - 1, g(x, c) = c - 1."""
    Z = S * T
    A = [[F(0)] * Z for _ in range(Z)]
    for x in range(S):
        for c in range(T):
            nxt = SIGMA[x] - 1 if c == 0 else c - 1
            for x2 in range(S):
                A[x * T + c][x2 * T + nxt] = P[x][x2]
    start = [F(0)] * Z
    for x in range(S):
        start[x * T] = MU0[x]
    return A, start


def main() -> None:
    A, start = hmm_exact()
    Z = S * T
    checked = 0
    for n in range(N_MAX + 1):
        for path in itertools.product(range(S), repeat=n + 1):
            p = path_probability(P, MU0, path)
            y = pulls_of_path(path, SIGMA)
            # HMM mass of the state path (summed over c-paths) and of (path, y(path))
            a_all = [start[z] if z // T == path[0] else F(0) for z in range(Z)]
            a_y = [a if ((z % T == 0) == bool(y[0])) else F(0) for z, a in enumerate(a_all)]
            for t in range(1, n + 1):
                a_all = [sum(a_all[u] * A[u][z] for u in range(Z)) if z // T == path[t] else F(0)
                         for z in range(Z)]
                a_y = [sum(a_y[u] * A[u][z] for u in range(Z))
                       if z // T == path[t] and ((z % T == 0) == bool(y[t])) else F(0)
                       for z in range(Z)]
            require(sum(a_all) == p, (path, sum(a_all), p))
            require(sum(a_y) == p, (path, sum(a_y), p))  # so every other pattern has mass 0
            checked += 1
    print(f"joint law of (states, pulls) reproduced exactly on {checked} state paths")

    model = EveModel(MarkovSource(np.array(P, dtype=float), np.array(MU0, dtype=float)),
                     TimingPolicy(np.array(SIGMA), T))
    hmm = per_step_hmm(model)
    require(max_abs_diff(hmm.transition, A) <= 1e-15)
    require(max_abs_diff(hmm.start, start) == 0.0)
    print("goeformal.per_step_hmm == the HMM of the proof (transition, start)")

    worst = 0.0
    for path in itertools.product(range(S), repeat=N_MAX + 1):
        if path_probability(P, MU0, path) == 0:
            continue
        y = pulls_of_path(path, SIGMA)
        exact, like = posteriors(P, MU0, SIGMA, y)
        post, loglik = per_step_forward_backward(hmm, np.array(y))
        worst = max(worst, max_abs_diff(post, exact), abs(loglik - float(np.log(float(like)))))
    require(worst <= 1e-12, worst)
    print(f"forward-backward on goeformal's HMM = exact posteriors (max error {worst:.1e})")
    print("OK")


if __name__ == "__main__":
    main()
