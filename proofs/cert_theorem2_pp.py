"""Certificate for proofs/theorem2_periodic_polling.md, Lemma 1 and Theorem 2(d)
(exact rational arithmetic).

On a 3-state ergodic chain with μ0 != μ and periodic polling T = 2 (and T = 3):
every state path produces the same pull pattern, and Eve's exact posterior of s(m) given
y(0..n) (enumeration of all 3^(n+1) paths) equals μ0 P^m, for every m <= n <= 7. From
μ0 = μ (the exact rational stationary law) every posterior equals μ exactly, so
L_E(n; D) = 0 exactly. goeformal's leakage_trace agrees to 1e-12.

    .venv/bin/python proofs/cert_theorem2_pp.py
"""

from __future__ import annotations

import itertools

import numpy as np
from _exact import (
    frac_matrix,
    frac_vector,
    leakage,
    posteriors,
    pulls_of_path,
    require,
    stationary,
    vecmat,
)

from goeformal.chains import MarkovSource
from goeformal.eavesdropping import EveModel, leakage_trace
from goeformal.scheduling import TimingPolicy

P = frac_matrix([[1, 2, 1], [0, 1, 3], [2, 1, 0]])
MU0 = frac_vector([1, 0, 0])
S, N, D = 3, 7, 3


def certify(mu0, T: int) -> float:
    sigma = (T,) * S
    mu = stationary(P)
    src = MarkovSource(np.array(P, dtype=float), np.array(mu0, dtype=float))
    model = EveModel(src, TimingPolicy(np.array(sigma), T))
    y_all = tuple(int(m % T == 0) for m in range(N + 1))
    patterns = {pulls_of_path(p, sigma) for p in itertools.product(range(S), repeat=N + 1)}
    require(patterns == {y_all}, patterns)  # the pattern is deterministic
    blind = [list(mu0)]
    for _ in range(N):
        blind.append(vecmat(blind[-1], P))
    L = leakage_trace(model, np.array(y_all, dtype=bool), D).leakage
    worst = 0.0
    for n in range(N + 1):
        post, like = posteriors(P, mu0, sigma, y_all[: n + 1])
        require(like == 1)
        require(post == blind[: n + 1], n)  # exact equality with μ0 P^m
        want = leakage([post[n - d] for d in range(min(D, n) + 1)], mu)
        worst = max(worst, abs(float(L[n]) - want))
    require(worst <= 1e-12, worst)
    return worst


def main() -> None:
    mu = stationary(P)
    require(vecmat(mu, P) == mu)
    print(f"μ = {[str(x) for x in mu]} (exact), μ0 = {[str(x) for x in MU0]}")
    for T in (2, 3):
        w = certify(MU0, T)
        print(f"T={T}, μ0 != μ: pattern deterministic; posteriors == μ0 P^m exactly for m <= n "
              f"<= {N}; goeformal's L_E within {w:.1e}")
        w = certify(mu, T)
        src = MarkovSource(np.array(P, dtype=float), np.array(mu, dtype=float))
        m = EveModel(src, TimingPolicy(np.full(S, T), T))
        L = leakage_trace(m, np.arange(N + 1) % T == 0, D).leakage
        require(np.abs(L).max() <= 1e-12)
        print(f"T={T}, μ0 = μ: every posterior == μ exactly, so L_E = 0 exactly; goeformal "
              f"max |L_E| = {np.abs(L).max():.1e}")
    print("OK")


if __name__ == "__main__":
    main()
