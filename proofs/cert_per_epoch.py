"""Certificate for proofs/per_epoch_recursion.md (exact rational arithmetic).

On a 3-state chain, σ = (1, 1, 2), T_max = 2, for every pull pattern of positive
probability on steps 0..6:

1. the paper's forward recursion f_k(s) = Σ_{s'} f_{k-1}(s') [σ(s') = τ_k] (P^τ_k)_{s',s}
   equals the per-step HMM forward variable α_{t_k}(s, c = 0) = Pr(s(t_k) = s, y(0..t_k));
2. the exact smoothed law of s(t_k) is ∝ f_k b_k with the exact initialisation
   b_K(s) = [σ(s) > n - t_K], and after the last pull Pr(s(t_K + ℓ) | y) ∝ (f_K ⊙ b_K) P^ℓ;
3. the paper's uniform b_K gives a different answer at t_K exactly when the silence
   indicator is not constant on the support of f_K (counted and shown);
4. goeformal's smoother (smoother="exact") equals the enumeration.

    .venv/bin/python proofs/cert_per_epoch.py
"""

from __future__ import annotations

import itertools
from fractions import Fraction as F

import numpy as np
from _exact import (
    frac_matrix,
    frac_vector,
    max_abs_diff,
    normalise,
    path_probability,
    posteriors,
    powers,
    pulls_of_path,
    require,
    vecmat,
)

from goeformal.chains import MarkovSource
from goeformal.eavesdropping import EveModel, smooth
from goeformal.scheduling import TimingPolicy

P = frac_matrix([[2, 1, 1], [1, 2, 1], [1, 1, 2]])
MU0 = frac_vector([3, 2, 1])
SIGMA = (1, 1, 2)
T = 2
S = 3
N = 6
PK = powers(P, T)


def per_step_forward(y):
    """α_m(x, c) = Pr(s(m) = x, c(m) = c, y(0..m)) by the per-step HMM recursion."""
    Z = S * T
    alpha = [MU0[z // T] if z % T == 0 else F(0) for z in range(Z)]
    out = [alpha]
    for m in range(1, len(y)):
        nxt = [F(0)] * Z
        for z, a in enumerate(alpha):
            if a == 0:
                continue
            x, c = divmod(z, T)
            c2 = SIGMA[x] - 1 if c == 0 else c - 1
            for x2 in range(S):
                nxt[x2 * T + c2] += a * P[x][x2]
        alpha = [a if ((z % T == 0) == bool(y[m])) else F(0) for z, a in enumerate(nxt)]
        out.append(alpha)
    return out


def epoch_forward(y):
    """The paper's f_k (unnormalised), f_0 = μ0."""
    t = [m for m, v in enumerate(y) if v]
    f = [list(MU0)]
    for k in range(1, len(t)):
        tau = t[k] - t[k - 1]
        e = [f[-1][s] if SIGMA[s] == tau else F(0) for s in range(S)]
        f.append(vecmat(e, PK[tau]))
    return t, f


def backward(y, t, silence_exact: bool):
    n = len(y) - 1
    K = len(t) - 1
    b = [F(int(SIGMA[s] > n - t[K])) if silence_exact else F(1, S) for s in range(S)]
    bs = [b]
    for k in range(K - 1, -1, -1):
        tau = t[k + 1] - t[k]
        b = [F(int(SIGMA[s] == tau)) * sum(PK[tau][s][j] * b[j] for j in range(S))
             for s in range(S)]
        bs.insert(0, b)
    return bs


def main() -> None:
    model = EveModel(MarkovSource(np.array(P, dtype=float), np.array(MU0, dtype=float)),
                     TimingPolicy(np.array(SIGMA), T))
    patterns = set()
    for path in itertools.product(range(S), repeat=N + 1):
        if path_probability(P, MU0, path) > 0:
            patterns.add(pulls_of_path(path, SIGMA))
    n_differ = n_informative = 0
    worst = 0.0
    for y in sorted(patterns):
        exact, like = posteriors(P, MU0, SIGMA, y)
        alpha = per_step_forward(y)
        t, f = epoch_forward(y)
        for k, tk in enumerate(t):  # 1. forward recursion = per-step filter at pulls
            require([alpha[tk][s * T] for s in range(S)] == f[k], (y, k))
            require(all(alpha[tk][z] == 0 for z in range(S * T) if z % T != 0))
        b_exact = backward(y, t, True)
        b_paper = backward(y, t, False)
        for k, tk in enumerate(t):  # 2. exact φ_k ∝ f_k b_k
            require(normalise([f[k][s] * b_exact[k][s] for s in range(S)]) == exact[tk], (y, k))
        n, K = len(y) - 1, len(t) - 1
        g = [f[K][s] * b_exact[K][s] for s in range(S)]
        for ell in range(n - t[K] + 1):  # 2'. after the last pull
            prop = g
            for _ in range(ell):
                prop = vecmat(prop, P)
            require(normalise(prop) == exact[t[K] + ell], (y, ell))
        silence = {SIGMA[s] > n - t[K] for s in range(S) if f[K][s] > 0}
        paper_K = normalise([f[K][s] * b_paper[K][s] for s in range(S)])
        informative = len(silence) > 1
        n_informative += informative
        n_differ += paper_K != exact[t[K]]
        require((paper_K != exact[t[K]]) == informative, y)  # 3.
        got = smooth(model, np.array(y)).posteriors  # 4.
        worst = max(worst, max_abs_diff(got, exact))
        require(abs(smooth(model, np.array(y)).loglik - float(np.log(float(like)))) <= 1e-12)
    require(worst <= 1e-12, worst)
    print(f"{len(patterns)} patterns on steps 0..{N}: per-epoch f_k = per-step filter at every "
          "pull; exact φ_k ∝ f_k b_k with b_K = [σ > n - t_K]; tail ∝ (f_K ⊙ b_K) P^ℓ")
    print(f"uniform b_K wrong at t_K on {n_differ} patterns = the {n_informative} whose "
          "silence indicator is not constant on supp f_K")
    y = (1, 1, 0)
    exact, _ = posteriors(P, MU0, SIGMA, y)
    t, f = epoch_forward(y)
    print(f"example y = {y}: exact Pr(s(1) | y) = {[str(x) for x in exact[1]]}, "
          f"paper (uniform b_K) {[str(x) for x in normalise(f[1])]}")
    print(f"goeformal smooth(smoother='exact') = enumeration (max error {worst:.1e})")
    print("OK")


if __name__ == "__main__":
    main()
