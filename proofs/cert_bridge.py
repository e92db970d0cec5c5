"""Certificate for proofs/bridge.md (exact rational arithmetic).

1. Lemma (exact bridge) on a 3-state chain: for every pattern on steps 0..6 and every
   step m strictly between two pulls t_k < m < t_{k+1},
   Pr(s(m) | y) = Σ Pr(s(t_k) = a, s(t_{k+1}) = b | y) (P^ℓ)_{a,s} (P^{τ-ℓ})_{s,b} / (P^τ)_{a,b}.
2. The minimal counterexample hypothesis found (checks/search.py "paper_bridge"): the
   paper's product of marginals gives (1/3, 2/3, 0) where the exact belief is (1/2, 1/2, 0),
   although s(t_k) is known exactly and the pattern ends with a pull.
3. Sufficient conditions for coincidence: both epoch states known; an i.i.d. source.
4. goeformal's smooth(smoother="exact") and smoother="paper" reproduce 1 and 2.

    .venv/bin/python proofs/cert_bridge.py
"""

from __future__ import annotations

import itertools

import numpy as np
from _exact import (
    frac_matrix,
    frac_vector,
    max_abs_diff,
    normalise,
    pairwise_epoch_posterior,
    path_probability,
    posteriors,
    powers,
    pulls_of_path,
    require,
)

from goeformal.chains import MarkovSource
from goeformal.eavesdropping import EveModel, smooth
from goeformal.scheduling import TimingPolicy


def bridge(P, J, tau, ell):
    S = len(P)
    Pk = powers(P, tau)
    out = [sum(J[a][b] * Pk[ell][a][s] * Pk[tau - ell][s][b] / Pk[tau][a][b]
               for a in range(S) for b in range(S) if Pk[tau][a][b] != 0) for s in range(S)]
    return out


def paper_product(P, phi_k, phi_k1, tau, ell):
    S = len(P)
    Pk = powers(P, tau)
    return normalise([sum(phi_k[a] * phi_k1[b] * Pk[ell][a][s] * Pk[tau - ell][s][b]
                          for a in range(S) for b in range(S)) for s in range(S)])


def model_of(P, mu0, sigma, t_max):
    src = MarkovSource(np.array(P, dtype=float), np.array(mu0, dtype=float))
    return EveModel(src, TimingPolicy(np.array(sigma), t_max))


def lemma() -> int:
    P = frac_matrix([[2, 1, 0], [1, 1, 1], [0, 3, 1]])
    mu0 = frac_vector([1, 1, 1])
    sigma, S, N = (3, 1, 2), 3, 6
    pats = {pulls_of_path(p, sigma) for p in itertools.product(range(S), repeat=N + 1)
            if path_probability(P, mu0, p) > 0}
    count = 0
    for y in pats:
        exact, _ = posteriors(P, mu0, sigma, y)
        t = [m for m, v in enumerate(y) if v]
        for k in range(len(t) - 1):
            J = pairwise_epoch_posterior(P, mu0, sigma, y, t[k], t[k + 1])
            for ell in range(1, t[k + 1] - t[k]):
                require(bridge(P, J, t[k + 1] - t[k], ell) == exact[t[k] + ell], (y, k, ell))
                count += 1
    return count


def counterexample() -> None:
    P = frac_matrix([[1, 1, 0], [0, 0, 1], [1, 0, 0]])
    mu0 = frac_vector([0, 0, 1])
    sigma, y = (2, 1, 1), (1, 1, 0, 1)
    exact, _ = posteriors(P, mu0, sigma, y)
    J = pairwise_epoch_posterior(P, mu0, sigma, y, 1, 3)
    require(bridge(P, J, 2, 1) == exact[2])
    paper = paper_product(P, exact[1], exact[3], 2, 1)
    require(exact[1] == frac_vector([1, 0, 0]))  # s(t_k) known
    require(exact[2] == frac_vector([1, 1, 0]) and paper == frac_vector([1, 2, 0]))
    m = model_of(P, mu0, sigma, 2)
    require(max_abs_diff(smooth(m, np.array(y)).posteriors, exact) <= 1e-12)
    require(max_abs_diff(smooth(m, np.array(y), smoother="paper").posteriors[2], paper) <= 1e-12)
    print(f"counterexample: exact Pr(s(2) | y) = {[str(x) for x in exact[2]]}, "
          f"paper product = {[str(x) for x in paper]} (goeformal agrees with both)")


def coincidences() -> None:
    # both epoch states known: deterministic σ-revealing chain, pattern ending with a pull
    P = frac_matrix([[1, 1, 1], [1, 2, 0], [0, 1, 1]])
    mu0 = frac_vector([0, 1, 0])
    sigma, y = (3, 2, 1), (1, 0, 1, 0, 0, 1, 1)
    exact, _ = posteriors(P, mu0, sigma, y)
    for k, (a, b) in enumerate([(0, 2), (2, 5)]):
        require(max(exact[a]) == 1 and max(exact[b]) == 1, k)  # both known
        for ell in range(1, b - a):
            require(paper_product(P, exact[a], exact[b], b - a, ell) == exact[a + ell])
    # i.i.d. source: every row of P the same law
    row = [1, 2, 3]
    P = frac_matrix([row] * 3)
    mu0 = frac_vector([2, 1, 1])
    sigma, S, N = (1, 2, 3), 3, 6
    n_cases = 0
    pats = {pulls_of_path(p, sigma) for p in itertools.product(range(S), repeat=N + 1)
            if path_probability(P, mu0, p) > 0}
    for y in sorted(p for p in pats if p[-1]):
        exact, _ = posteriors(P, mu0, sigma, y)
        t = [m for m, v in enumerate(y) if v]
        for k in range(len(t) - 1):
            for ell in range(1, t[k + 1] - t[k]):
                require(
                    paper_product(P, exact[t[k]], exact[t[k + 1]], t[k + 1] - t[k], ell)
                    == exact[t[k] + ell],
                    (y, k, ell),
                )
                n_cases += 1
    print(f"coincide: both epoch states known; i.i.d. source ({n_cases} in-between steps)")


def main() -> None:
    print(f"exact bridge lemma verified on {lemma()} in-between steps")
    counterexample()
    coincidences()
    print("OK")


if __name__ == "__main__":
    main()
