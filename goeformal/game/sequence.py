"""The true optimum: Bob's history-dependent strategies, by the sequence-form LP.

In the finite game Bob has perfect recall: at each pull he knows every state he received
and every interval he chose. By Kuhn's theorem his mixed strategies are then equivalent to
behavioural ones, and the sequence form (Koller, Megiddo & von Stengel 1996) turns the
game into an LP whose size is linear in Bob's game tree instead of his number of pure
strategies (``proofs/sequence_form.md``).

**Bob's tree.** An information set is a history ``h = (s(t_0), τ_1, s(t_1), …, s(t_k))``
with ``t_0 = 0`` and ``t_k < N``; its actions are the intervals ``τ ∈ 1..T_max``. All
intervals with ``t_k + τ ≥ N`` lead to the same play inside the horizon (no further pull),
so they are merged into one action, ``τ = N - t_k`` ("no pull before the horizon"). The
chance moves after an action are the rows of ``P^τ``. A *sequence* is a pair ``(h, τ)``;
a realization plan ``r`` gives each sequence the probability that Bob plays it when chance
reaches ``h``, with the flow constraints ``Σ_τ r(h, τ) = r(parent(h))`` (``= 1`` at the
roots, one per ``s(0)`` with ``μ0 > 0``).

**Payoffs.** With ``π(h)`` the chance probability of ``h`` (``μ0 Π P^τ``):

* Bob's expected reward is ``Σ_{(h,τ)} r(h, τ) π(h) [(1 - β) + Σ_{Δ<d} m(s_k, Δ)]``,
  ``d = min(τ, N - t_k)``;
* Eve's joint ``J_r[(t, o), s] = Pr_r(y(0..L_t) = o, s(t) = s)`` is
  ``Σ r(h, τ) π(h) φ_t(h)[s]`` over the sequences whose pulls up to ``L_t`` are ``o``, i.e.
  ``o = (t_0..t_k)`` and ``t_k ≤ L_t < t_k + τ``, where ``φ_t(h)`` is the law of ``s(t)``
  given ``h``: the exact bridge between two pulls of ``h``, ``P^(t - t_k)`` after the last.

Both are linear in ``r``; Eve's best response is her MAP guess per ``(t, o)``, so the value
is the epigraph LP ``max R·r - ε Σ u_{t,o}`` s.t. ``u_{t,o} ≥ J_r[(t,o), s]``, the flow
constraints and ``r ≥ 0``, built sparse and solved by HiGHS.

**Certificate**, recomputed from the strategies: Bob's guarantee is his plan's payoff
against Eve's exact MAP response; Eve's guarantee is the value of Bob's best response to
her behavioural ``q`` by backward induction over his tree. It passes iff their gap is
``≤ tol``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import linprog

from goeformal._results import Result
from goeformal._validation import check_int, check_real, check_type
from goeformal.errors import InvalidArgument
from goeformal.game._quiet import quiet_stdout
from goeformal.game.lp import DEFAULT_TOL, Certificate, CertifiedResult, _make_certificate
from goeformal.game.model import Pattern, TimingGame

__all__ = [
    "DEFAULT_MAX_SEQUENCES",
    "BobTree",
    "HistoryEquilibrium",
    "bob_tree",
    "history_best_response",
    "history_guarantee",
    "solve_sequence_form",
]

#: Largest number of Bob sequences :func:`bob_tree` will build (about 1 GB at the limit).
DEFAULT_MAX_SEQUENCES = 3_000_000

#: A history: ``(pull times, received states)``, both starting at step 0 / ``s(0)``.
History = tuple[tuple[int, ...], tuple[int, ...]]


@dataclass(frozen=True, eq=False)
class BobTree(Result):
    """Bob's game tree in sequence form (module docstring), with every payoff coefficient.

    Attributes
    ----------
    game : TimingGame
    histories : tuple of History
        Information set ``i``: ``(pull times, received states)``; parents come before
        children.
    chance : ndarray, shape (n_infosets,)
        ``π(h)``, the chance probability of reaching each information set.
    parent : ndarray of int, shape (n_infosets,)
        The sequence leading to each information set (``-1`` at a root).
    seq_infoset : ndarray of int, shape (n_sequences,)
        The information set each sequence ``(h, τ)`` starts from.
    seq_tau : ndarray of int, shape (n_sequences,)
        Its interval ``τ``; ``τ = N - t_k`` is the merged "no pull before the horizon".
    reward : ndarray, shape (n_sequences,)
        ``π(h)`` times the reward collected over the interval (Bob's payoff ``R·r``).
    joint : scipy.sparse.csr_matrix, shape (K |S|, n_sequences)
        Row ``i |S| + s``: the coefficient of ``r`` in ``J_r[observations[i], s]``.
    observations : tuple of (t, Pattern)
        Eve's information sets ``(t, o)`` reachable under some Bob strategy.
    """

    game: TimingGame
    histories: tuple[History, ...]
    chance: NDArray[np.float64]
    parent: NDArray[np.int64]
    seq_infoset: NDArray[np.int64]
    seq_tau: NDArray[np.int64]
    reward: NDArray[np.float64]
    joint: sp.csr_matrix
    observations: tuple[tuple[int, Pattern], ...]

    @property
    def n_infosets(self) -> int:
        return len(self.histories)

    @property
    def n_sequences(self) -> int:
        return int(self.seq_tau.size)

    @property
    def n_observations(self) -> int:
        return len(self.observations)

    @cached_property
    def first_sequence(self) -> NDArray[np.int64]:
        """``first_sequence[i]``: index of information set ``i``'s first action (its actions
        are consecutive, ``first_sequence[i] .. first_sequence[i + 1] - 1``)."""
        starts = np.searchsorted(self.seq_infoset, np.arange(self.n_infosets + 1))
        starts.setflags(write=False)
        return starts

    def flow_matrix(self) -> tuple[sp.csr_matrix, NDArray[np.float64]]:
        """``(A, b)`` with ``A r = b`` the flow constraints of a realization plan."""
        n_i, n_s = self.n_infosets, self.n_sequences
        rows = [self.seq_infoset]
        cols = [np.arange(n_s)]
        vals = [np.ones(n_s)]
        child = np.flatnonzero(self.parent >= 0)
        rows.append(child)
        cols.append(self.parent[child])
        vals.append(-np.ones(child.size))
        A = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(n_i, n_s),
        )
        b = (self.parent < 0).astype(float)
        return A, b


def _check_sequences(game: TimingGame, max_sequences: int) -> int:
    """Count Bob's sequences before building anything (refuse above ``max_sequences``)."""
    N, T, S = game.horizon, game.t_max, game.n_states
    powers = game.source.matrix_powers(T)
    support = [(powers[tau] > 0) for tau in range(T + 1)]
    # count[t][s]: sequences in the subtree of an information set with last pull t, state s
    count = np.zeros((N + 1, S))
    for t in range(N - 1, -1, -1):
        inside = min(T, N - 1 - t)
        total = np.full(S, float(inside + (1 if T > N - 1 - t else 0)))
        for tau in range(1, inside + 1):
            total += support[tau].astype(float) @ count[t + tau]
        count[t] = total
    mu0 = np.asarray(game.source.mu0)
    n = float(count[0][mu0 > 0].sum())
    if n > max_sequences:
        raise InvalidArgument(
            "max_sequences",
            f"Bob's tree has {n:.4g} sequences > max_sequences={max_sequences}; lower "
            "horizon, n_states or t_max (--horizon, --states, --tmax), or raise max_sequences",
        )
    return int(n)


def bob_tree(game: TimingGame, *, max_sequences: int = DEFAULT_MAX_SEQUENCES) -> BobTree:
    """Build Bob's tree and the exact sequence-form coefficients (module docstring).

    Raises
    ------
    InvalidArgument
        ``max_sequences``: the tree, counted before it is built, is larger.

    Examples
    --------
    >>> from goeformal.chains import MarkovSource
    >>> g = TimingGame(MarkovSource([[0.9, 0.1], [0.3, 0.7]]), horizon=3, D=0, beta=0.5,
    ...                epsilon=1.0, t_max=2)
    >>> tree = bob_tree(g)
    >>> tree.n_infosets, tree.n_sequences, tree.n_observations
    (18, 24, 6)
    """
    check_type(game, "game", TimingGame)
    max_sequences = check_int(max_sequences, "max_sequences", low=1)
    _check_sequences(game, max_sequences)
    N, T, S = game.horizon, game.t_max, game.n_states
    powers = game.source.matrix_powers(T)
    mapr = game.scheduling_problem.map_reward  # m[s, Δ-1]
    wait_cum = np.concatenate([np.zeros((S, 1)), np.cumsum(mapr, axis=1)], axis=1)
    ends = np.array([game.observation_end(t) for t in range(N)])
    mu0 = np.asarray(game.source.mu0)
    rp = 1.0 - game.beta

    histories: list[History] = []
    chance: list[float] = []
    parent: list[int] = []
    for s in range(S):
        if mu0[s] > 0:
            histories.append(((0,), (s,)))
            chance.append(float(mu0[s]))
            parent.append(-1)
    seq_infoset: list[int] = []
    seq_tau: list[int] = []
    reward: list[float] = []
    obs_index: dict[tuple[int, Pattern], int] = {}
    rows: list[NDArray[np.int64]] = []
    cols: list[NDArray[np.int64]] = []
    vals: list[NDArray[np.float64]] = []
    states_idx = np.arange(S)
    i = 0
    while i < len(histories):  # breadth first: children are appended after their parent
        times, states = histories[i]
        pi = chance[i]
        tk, sk = times[-1], states[-1]
        inside = min(T, N - 1 - tk)
        taus = list(range(1, inside + 1)) + ([N - tk] if T > N - 1 - tk else [])
        # the law of s(t) given h, for every t the sequences of h can cover
        laws: dict[int, NDArray[np.float64]] = {}
        for tau in taus:
            j = len(seq_tau)
            seq_infoset.append(i)
            seq_tau.append(tau)
            d = min(tau, N - tk)
            reward.append(pi * (rp + float(wait_cum[sk, d - 1])))
            # Eve's information sets covered: L_t in [t_k, t_k + τ)
            for t in np.flatnonzero((ends >= tk) & (ends < tk + tau)):
                t = int(t)
                law = laws.get(t)
                if law is None:
                    law = laws[t] = _state_law(t, times, states, powers)
                key = (t, times)
                o = obs_index.setdefault(key, len(obs_index))
                nz = np.flatnonzero(law)
                rows.append(o * S + states_idx[nz])
                cols.append(np.full(nz.size, j))
                vals.append(pi * law[nz])
            if tk + tau <= N - 1:
                row = powers[tau, sk]
                for s2 in np.flatnonzero(row > 0):
                    histories.append(((*times, tk + tau), (*states, int(s2))))
                    chance.append(pi * float(row[s2]))
                    parent.append(j)
        i += 1
    K = len(obs_index)
    joint = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(K * S, len(seq_tau)),
    )
    observations = tuple(sorted(obs_index, key=obs_index.__getitem__))
    return BobTree(
        game,
        tuple(histories),
        np.array(chance),
        np.array(parent, dtype=np.int64),
        np.array(seq_infoset, dtype=np.int64),
        np.array(seq_tau, dtype=np.int64),
        np.array(reward),
        joint,
        observations,
    )


def _state_law(
    t: int, times: tuple[int, ...], states: tuple[int, ...], powers: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Law of ``s(t)`` given the received history: a point mass at a pull, the exact bridge
    ``P^ℓ[s_i, x] P^(τ-ℓ)[x, s_(i+1)] / P^τ[s_i, s_(i+1)]`` between pulls, ``P^ℓ[s_k]``
    after the last one."""
    k = int(np.searchsorted(times, t, side="right")) - 1
    a, s = times[k], states[k]
    if t == a:
        out = np.zeros(powers.shape[1])
        out[s] = 1.0
        return out
    if k + 1 < len(times):
        b, s2 = times[k + 1], states[k + 1]
        return powers[t - a, s] * powers[b - t, :, s2] / powers[b - a, s, s2]
    return powers[t - a, s]


# --------------------------------------------------------------------------- evaluation


def history_guarantee(tree: BobTree, r: NDArray[np.float64]) -> float:
    """What the realization plan ``r`` guarantees Bob against Eve's exact MAP response:
    ``R·r - ε Σ_{t,o} max_s J_r[(t, o), s]``."""
    check_type(tree, "tree", BobTree)
    J = (tree.joint @ r).reshape(tree.n_observations, tree.game.n_states)
    return float(tree.reward @ r - tree.game.epsilon * J.max(axis=1).sum())


def history_best_response(
    tree: BobTree, q: NDArray[np.float64]
) -> tuple[float, NDArray[np.float64]]:
    """Bob's best response to Eve's behavioural strategy ``q[(t, o), s]`` by backward
    induction over his tree: ``(value, pure realization plan)``."""
    check_type(tree, "tree", BobTree)
    q = np.asarray(q, dtype=float)
    if q.shape != (tree.n_observations, tree.game.n_states):
        raise InvalidArgument(
            "q", f"q must have shape ({tree.n_observations}, {tree.game.n_states}), "
            f"got {q.shape}"
        )
    coef = tree.reward - tree.game.epsilon * (tree.joint.T @ q.ravel())
    n_i = tree.n_infosets
    first = tree.first_sequence
    below = np.zeros(tree.n_sequences)  # value of the subtrees after each sequence
    value = np.empty(n_i)
    best = np.empty(n_i, dtype=np.int64)
    for i in range(n_i - 1, -1, -1):
        lo, hi = first[i], first[i + 1]
        cand = coef[lo:hi] + below[lo:hi]
        k = int(np.argmax(cand))
        best[i], value[i] = lo + k, cand[k]
        p = tree.parent[i]
        if p >= 0:
            below[p] += value[i]
    plan = np.zeros(tree.n_sequences)
    for i in range(n_i):  # parents first: play the best action where the plan reaches
        p = tree.parent[i]
        if p < 0 or plan[p] > 0:
            plan[best[i]] = 1.0
    roots = tree.parent < 0
    return float(value[roots].sum()), plan


# --------------------------------------------------------------------------- equilibrium


@dataclass(frozen=True, eq=False)
class HistoryEquilibrium(CertifiedResult):
    """A certified equilibrium of the game over Bob's history-dependent strategies.

    Attributes
    ----------
    value : float
    plan : ndarray, shape (n_sequences,)
        Bob's realization plan ``r``.
    eve_strategy : ndarray, shape (K, S)
        Eve's behavioural strategy ``q[(t, o), s]`` over ``tree.observations``.
    certificate : Certificate
    tree : BobTree
    solver, status : str
    seconds : float
        Wall time of the LP solve (the tree is built before).
    """

    value: float
    plan: NDArray[np.float64]
    eve_strategy: NDArray[np.float64]
    certificate: Certificate
    tree: BobTree
    solver: str
    status: str
    seconds: float = field(default=math.nan)
    method: str = "sequence-form"

    @property
    def tables(self):  # type: ignore[override]
        return self.tree

    @property
    def bob_strategy(self):  # type: ignore[override]
        return self.behavioural()

    def behavioural(self, atol: float = 1e-9) -> dict[History, dict[int, float]]:
        """Bob's behavioural strategy: for every history his plan reaches with probability
        ``> atol``, the law of his next interval ``{τ: probability}`` (``τ = N - t_k`` is
        "no pull before the horizon")."""
        tree = self.tree
        r = self.plan
        first = tree.first_sequence
        out: dict[History, dict[int, float]] = {}
        for i, h in enumerate(tree.histories):
            p = tree.parent[i]
            reach = 1.0 if p < 0 else float(r[p])
            if reach <= atol:
                continue
            lo, hi = first[i], first[i + 1]
            law = {int(tree.seq_tau[j]): float(r[j] / reach) for j in range(lo, hi)
                   if r[j] / reach > atol}
            out[h] = law
        return out

    def bob_support(self, atol: float | None = None) -> dict[str, float]:  # type: ignore[override]
        """``{readable history: law of τ}`` (see :meth:`describe`) for the histories whose
        choice is not deterministic."""
        return {
            _history_label(h, self.tree.game.horizon): law  # type: ignore[misc]
            for h, law in self.behavioural().items() if len(law) > 1
        }

    def describe(self, atol: float = 1e-9) -> str:
        """Bob's behavioural strategy, one line per reachable history."""
        N = self.tree.game.horizon
        lines = []
        for h, law in self.behavioural(atol).items():
            tk = h[0][-1]
            choice = ", ".join(
                (f"τ={tau}" if tk + tau < N else "no pull") + f": {p:.4g}"
                for tau, p in sorted(law.items())
            )
            lines.append(f"{_history_label(h, N)} -> {choice}")
        return "\n".join(lines)


def _history_label(h: History, horizon: int) -> str:
    times, states = h
    return " ".join(f"t={t}:s={s}" for t, s in zip(times, states, strict=True))


def solve_sequence_form(
    game: TimingGame,
    *,
    tol: float = DEFAULT_TOL,
    max_sequences: int = DEFAULT_MAX_SEQUENCES,
    tree: BobTree | None = None,
) -> HistoryEquilibrium:
    """Certified equilibrium over Bob's history-dependent strategies (module docstring).

    Parameters
    ----------
    game : TimingGame
    tol : float
        Certificate tolerance on the gap between the two recomputed guarantees.
    max_sequences : int
        Size guard of Bob's tree (:func:`bob_tree`).
    tree : BobTree, optional
        A tree already built for ``game``.

    Examples
    --------
    >>> from goeformal.chains import MarkovSource
    >>> g = TimingGame(MarkovSource([[0.0, 1.0], [0.5, 0.5]], mu0=[0.6, 0.4]), horizon=5,
    ...                D=0, beta=1.2, epsilon=0.3, t_max=3)
    >>> eq = solve_sequence_form(g)
    >>> eq.success, round(eq.value, 6)
    (True, 0.795)
    """
    check_type(game, "game", TimingGame)
    tol = check_real(tol, "tol", low=0.0)
    if tree is None:
        tree = bob_tree(game, max_sequences=max_sequences)
    else:
        check_type(tree, "tree", BobTree)
        if tree.game is not game:
            raise InvalidArgument("tree", "tree was built for a different game")
    S, K, n_s = game.n_states, tree.n_observations, tree.n_sequences
    eps = game.epsilon
    # variables [r (n_s, >= 0), u (K, free)]; minimise -(R·r - ε Σ u)
    c = np.concatenate([-tree.reward, np.full(K, eps)])
    E = sp.kron(sp.eye(K, format="csr"), np.ones((S, 1)), format="csr")
    A_ub = sp.hstack([tree.joint, -E], format="csr")
    A_flow, b_flow = tree.flow_matrix()
    A_eq = sp.hstack([A_flow, sp.csr_matrix((tree.n_infosets, K))], format="csr")
    bounds = [(0, None)] * n_s + [(None, None)] * K
    t0 = time.perf_counter()
    with quiet_stdout():
        res = linprog(c, A_ub=A_ub, b_ub=np.zeros(K * S), A_eq=A_eq, b_eq=b_flow,
                      bounds=bounds, method="highs")
    seconds = time.perf_counter() - t0
    if res.status != 0 or res.x is None:
        raise RuntimeError(f"sequence-form LP not solved: {res.message}")
    r = np.clip(res.x[:n_s], 0.0, None)
    primal = -float(res.fun)
    lam = -np.asarray(res.ineqlin.marginals).reshape(K, S)  # >= 0: epigraph multipliers
    lam = np.clip(lam, 0.0, None)
    sums = lam.sum(axis=1, keepdims=True)
    J = (tree.joint @ r).reshape(K, S)
    br = np.eye(S)[J.argmax(axis=1)]
    q = np.where(sums > 0.5 * eps, lam / np.where(sums > 0, sums, 1.0), br) if eps > 0 else br
    dual = -float(b_flow @ res.eqlin.marginals)
    bob_g = history_guarantee(tree, r)
    eve_g, _ = history_best_response(tree, q)
    cert = _make_certificate(primal, primal, dual, bob_g, eve_g, tol)
    return HistoryEquilibrium(primal, r, q, cert, tree, "HIGHS", str(res.message), seconds)
