"""Exact rational arithmetic for the certificates ``proofs/cert_*.py``.

Everything here works on ``fractions.Fraction`` matrices (lists of lists) and is written
from the definitions, independently of goeformal; the certificates compare goeformal's
floating-point answers with these exact ones.
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction as F

Vec = list[F]
Mat = list[list[F]]


class CertificateError(RuntimeError):
    """A certificate's claim failed: the script stops with a traceback and exit status 1."""


def require(condition: object, detail: object = "a certified claim is false") -> None:
    """Raise :class:`CertificateError` (with ``detail``) unless ``condition`` holds.

    The certificates check every claim with this, never with ``assert``: ``python -O``
    strips assert statements, and a certificate must fail on a false claim however it is
    run (``proofs/test_proofs.py`` runs each one with and without ``-O``).
    """
    if not condition:
        raise CertificateError(str(detail))


def frac_matrix(rows) -> Mat:
    """Rows of integer weights (or Fractions) normalised to a stochastic matrix."""
    out = []
    for r in rows:
        r = [F(x) for x in r]
        s = sum(r)
        out.append([x / s for x in r])
    return out


def frac_vector(w) -> Vec:
    w = [F(x) for x in w]
    s = sum(w)
    return [x / s for x in w]


def eye(n: int) -> Mat:
    return [[F(int(i == j)) for j in range(n)] for i in range(n)]


def matmul(A: Mat, B: Mat) -> Mat:
    return [[sum(A[i][k] * B[k][j] for k in range(len(B))) for j in range(len(B[0]))]
            for i in range(len(A))]


def vecmat(v: Vec, A: Mat) -> Vec:
    return [sum(v[k] * A[k][j] for k in range(len(A))) for j in range(len(A[0]))]


def powers(P: Mat, k: int) -> list[Mat]:
    out = [eye(len(P))]
    for _ in range(k):
        out.append(matmul(out[-1], P))
    return out


def normalise(v: Vec) -> Vec:
    s = sum(v)
    require(s != 0, "cannot normalise a zero vector")
    return [x / s for x in v]


def solve(A: Mat, b: Vec) -> Vec:
    """Gaussian elimination in exact arithmetic (``A`` square, non-singular)."""
    n = len(A)
    M = [[*A[i], b[i]] for i in range(n)]
    for c in range(n):
        p = next(r for r in range(c, n) if M[r][c] != 0)
        M[c], M[p] = M[p], M[c]
        for r in range(n):
            if r != c and M[r][c] != 0:
                f = M[r][c] / M[c][c]
                M[r] = [x - f * y for x, y in zip(M[r], M[c], strict=True)]
    return [M[i][n] / M[i][i] for i in range(n)]


def stationary(P: Mat) -> Vec:
    """The stationary law of an irreducible block: ``π (P - I) = 0``, ``Σ π = 1``."""
    n = len(P)
    A = [[P[j][i] - F(int(i == j)) for j in range(n)] for i in range(n)]
    A[-1] = [F(1)] * n
    return solve(A, [F(0)] * (n - 1) + [F(1)])


def closed_classes(M: Mat) -> list[list[int]]:
    k = len(M)
    reach = [[i == j or M[i][j] > 0 for j in range(k)] for i in range(k)]
    for m in range(k):  # Warshall
        for i in range(k):
            if reach[i][m]:
                for j in range(k):
                    reach[i][j] = reach[i][j] or reach[m][j]
    rec = [x for x in range(k) if all(reach[y][x] for y in range(k) if reach[x][y])]
    classes: list[list[int]] = []
    for x in rec:
        if not any(x in c for c in classes):
            classes.append([y for y in rec if reach[x][y] and reach[y][x]])
    return classes


def cesaro_law(M: Mat, x0: Vec) -> Vec:
    """``lim (1/N) Σ_{t<N} x0 M^t`` exactly: per closed class its stationary law, weighted
    by the absorption probability from ``x0``."""
    k = len(M)
    classes = closed_classes(M)
    rec = set(itertools.chain.from_iterable(classes))
    trans = [x for x in range(k) if x not in rec]
    law = [F(0)] * k
    for c in classes:
        pi = stationary([[M[i][j] for j in c] for i in c])
        w = sum(x0[i] for i in c)
        if trans:
            A = [[F(int(i == j)) - M[i][j] for j in trans] for i in trans]
            r = [sum(M[i][j] for j in c) for i in trans]
            a = solve(A, r)
            w += sum(x0[t] * a[i] for i, t in enumerate(trans))
        for i, s in enumerate(c):
            law[s] += w * pi[i]
    return law


# --------------------------------------------------------------------------- Eve


def pulls_of_path(path, sigma) -> tuple[int, ...]:
    y = [0] * len(path)
    t = 0
    while t < len(path):
        y[t] = 1
        t += sigma[path[t]]
    return tuple(y)


def path_probability(P: Mat, mu0: Vec, path) -> F:
    p = mu0[path[0]]
    for a, b in itertools.pairwise(path):
        p *= P[a][b]
    return p


def posteriors(P: Mat, mu0: Vec, sigma, pulls) -> tuple[list[Vec], F]:
    """``Pr(s(m) | y(0..n))`` for every ``m`` and ``Pr(y(0..n))``, by enumerating every
    state path of length ``n + 1``."""
    n, S = len(pulls) - 1, len(P)
    post = [[F(0)] * S for _ in range(n + 1)]
    total = F(0)
    for path in itertools.product(range(S), repeat=n + 1):
        if pulls_of_path(path, sigma) != tuple(pulls):
            continue
        p = path_probability(P, mu0, path)
        if p == 0:
            continue
        total += p
        for m, s in enumerate(path):
            post[m][s] += p
    require(total > 0, "impossible pattern")
    return [[x / total for x in row] for row in post], total


def pairwise_epoch_posterior(P: Mat, mu0: Vec, sigma, pulls, t1: int, t2: int) -> list[list[F]]:
    """``Pr(s(t1) = a, s(t2) = b | y(0..n))`` by enumeration."""
    n, S = len(pulls) - 1, len(P)
    J = [[F(0)] * S for _ in range(S)]
    total = F(0)
    for path in itertools.product(range(S), repeat=n + 1):
        if pulls_of_path(path, sigma) != tuple(pulls):
            continue
        p = path_probability(P, mu0, path)
        total += p
        J[path[t1]][path[t2]] += p
    return [[x / total for x in row] for row in J]


def entropy_bits(p) -> float:
    return -sum(float(x) * math.log2(float(x)) for x in p if x > 0)


def leakage(beliefs, mu: Vec) -> float:
    h = entropy_bits(mu)
    return max(1.0 - entropy_bits(b) / h for b in beliefs)


def as_float(v) -> list[float]:
    return [float(x) for x in v]


def max_abs_diff(a, b) -> float:
    import numpy as np

    return float(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)).max())
