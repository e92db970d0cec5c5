"""Countermeasures (Sec. III-C of the paper): periodic polling and ADE (Alg. 1).

ADE switches with hysteresis between the goal-oriented timing ``σ`` (mode ``ξ = 0``) and
periodic polling with period ``T`` (mode ``ξ = 1``). At each pull Bob predicts Eve's
leakage over the next interval under both choices and applies Alg. 1:

* in mode 0, switch to PP if ``L_sem >= L_max``, else keep ``σ(s)``;
* in mode 1, switch back to ``σ(s)`` if ``L_per < L_min``, else keep ``T``.

The prediction of a choice ``τ`` is the largest leakage ``L_E(n; D)`` over the steps
``n`` of the hypothetical interval (``τ - 1`` silent steps, then a pull), computed from
Eve's current exact belief (erratum 7 in ``docs/errata.md`` explains the choices the
paper leaves open). Two Eve models:

* ``"naive"``: Eve believes Bob always follows ``σ`` (the paper's setting); intervals
  that ``σ`` cannot produce are handled by the blind fallback
  (``on_impossible="blind"``). Bob predicts with that same model, reading both
  candidate intervals through ``σ``.
* ``"aware"``: Eve knows ADE (Kerckhoffs). Her hidden state per epoch is
  ``(ξ, s)``; because Bob's rule depends only on public timing history and on the
  received state, she can compute his mode map and uses ADE's own emission. Bob
  predicts the goal-oriented candidate as read through ``σ`` and the periodic one as
  uninformative (Eve knows a PP interval carries no information).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from goeformal._validation import check_int, check_real
from goeformal.chains import MarkovSource
from goeformal.eavesdropping import EveModel, EveTracker, Method
from goeformal.scheduling import TimingPolicy

__all__ = ["ADE", "EveKind", "ade_chooser", "ade_rule", "make_eve_tracker", "predict_leakage"]

EveKind = Literal["naive", "aware"]

GOAL, PERIODIC = 0, 1


def ade_rule(xi: int, l_sem: float, l_per: float, l_min: float, l_max: float) -> int:
    """Alg. 1 of the paper: the new mode (0 = goal-oriented, 1 = periodic).

    Examples
    --------
    >>> ade_rule(0, 0.7, 0.0, 0.4, 0.6), ade_rule(0, 0.5, 0.0, 0.4, 0.6)
    (1, 0)
    >>> ade_rule(1, 0.9, 0.3, 0.4, 0.6), ade_rule(1, 0.9, 0.5, 0.4, 0.6)
    (0, 1)
    """
    if isinstance(xi, bool) or xi not in (GOAL, PERIODIC):
        raise ValueError(f"xi must be {GOAL} (goal-oriented) or {PERIODIC} (periodic), got {xi!r}")
    check_real(l_sem, "l_sem")
    check_real(l_per, "l_per")
    lo = check_real(l_min, "l_min", low=0.0, high=1.0)
    hi = check_real(l_max, "l_max", low=0.0, high=1.0)
    if lo > hi:
        raise ValueError(f"l_min must be <= l_max, got l_min={lo}, l_max={hi}")
    return _ade_rule(xi, l_sem, l_per, l_min, l_max)


def _ade_rule(xi: int, l_sem: float, l_per: float, l_min: float, l_max: float) -> int:
    """:func:`ade_rule` without the argument checks (inner loop of :meth:`ADE.mode_map`)."""
    if xi == GOAL:
        return PERIODIC if l_sem >= l_max else GOAL
    return GOAL if l_per < l_min else PERIODIC


def predict_leakage(tracker: EveTracker, tau: int, tau_table: NDArray[np.int64] | None) -> float:
    """Largest ``L_E(n; D)`` over the hypothetical next interval of length ``tau``
    (``tau - 1`` silent steps then a pull), reading it through ``tau_table``.

    An interval that Eve's current belief rules out is predicted with the blind update:
    its value is never used for a state Eve considers possible."""
    if not isinstance(tracker, EveTracker):
        raise ValueError(f"tracker must be an EveTracker, got {type(tracker).__name__}")
    tau = check_int(tau, "tau", low=1, high=tracker.model.t_max)
    t = tracker.clone(tau_table=tau_table, on_impossible="blind")
    best = -np.inf
    for k in range(1, tau + 1):
        t.observe(k == tau)
        best = max(best, t.leakage())
    return float(best)


@dataclass(frozen=True)
class ADE:
    """Adaptive Defence against Eavesdropping (Alg. 1).

    Parameters
    ----------
    policy : TimingPolicy
        The goal-oriented timing ``σ`` (from :func:`goeformal.scheduling.solve_mpi`).
    period : int
        PP period ``T`` in ``1..t_max``.
    l_min, l_max : float
        Hysteresis thresholds, ``0 <= l_min <= l_max <= 1`` (paper: 0.4, 0.6).
    D : int
        Delay of the leakage Bob controls.
    eve : {"naive", "aware"}
    method : {"exact", "paper"}
        Eve's smoother used for the predictions.

    Examples
    --------
    >>> import numpy as np
    >>> from goeformal.chains import MarkovSource
    >>> from goeformal.countermeasures import ADE
    >>> from goeformal.experiments import simulate
    >>> from goeformal.scheduling import TimingPolicy
    >>> src = MarkovSource([[0.9, 0.1], [0.5, 0.5]])
    >>> ade = ADE(TimingPolicy([4, 1], 4), period=2, l_min=0.4, l_max=0.6, D=1, eve="aware")
    >>> ade.tables().tolist()               # intervals: mode 0 (σ) and mode 1 (PP)
    [[4, 1], [2, 2]]
    >>> ep = simulate(src, ade, 50, np.random.default_rng(0), beta=0.5, D=1)
    >>> ep.mode[:12].tolist()               # ADE's mode at each step: 1 = periodic polling
    [1, 1, 0, 0, 0, 0, 1, 1, 0, 1, 1, 0]
    >>> s = ep.summary(l_max=0.6)
    >>> s["periodic_fraction"], round(s["mean_leakage"], 4)
    (0.4, 0.2269)
    """

    policy: TimingPolicy
    period: int
    l_min: float = 0.4
    l_max: float = 0.6
    D: int = 5
    eve: EveKind = "naive"
    method: Method = "exact"

    def __post_init__(self) -> None:
        if not isinstance(self.policy, TimingPolicy):
            raise ValueError(f"policy must be a TimingPolicy, got {type(self.policy).__name__}")
        check_int(self.period, "period", low=1, high=self.policy.t_max)
        lo = check_real(self.l_min, "l_min", low=0.0, high=1.0)
        hi = check_real(self.l_max, "l_max", low=0.0, high=1.0)
        if lo > hi:
            raise ValueError(f"l_min must be <= l_max, got l_min={lo}, l_max={hi}")
        check_int(self.D, "D", low=0)
        if self.eve not in ("naive", "aware"):
            raise ValueError(f"eve must be 'naive' or 'aware', got {self.eve!r}")
        if self.method not in ("exact", "paper"):
            raise ValueError(f"method must be 'exact' or 'paper', got {self.method!r}")

    def tables(self) -> NDArray[np.int64]:
        """``tau_table[ξ, s]``: ``σ(s)`` in mode 0, ``T`` in mode 1."""
        sig = self.policy.sigma
        return np.stack([sig, np.full_like(sig, self.period)])

    def mode_map(self, tracker: EveTracker) -> NDArray[np.int64]:
        """``mode_map[ξ_prev, s]``: ADE's new mode after receiving ``s`` in mode ``ξ_prev``,
        from the public history held by ``tracker`` (whose last epoch is the new pull)."""
        sig = self.policy.sigma
        S = sig.size
        M = tracker.n_modes
        if self.eve == "naive":
            sem_table = per_table = None  # read through σ, as the naive Eve does
        else:
            sem_table = np.tile(sig, (M, 1))
            per_table = np.full((M, S), self.period)
        l_per = predict_leakage(tracker, self.period, per_table)
        l_sem = {int(v): predict_leakage(tracker, int(v), sem_table) for v in np.unique(sig)}
        out = np.empty((2, S), dtype=np.int64)
        for xi in (GOAL, PERIODIC):
            for s in range(S):
                out[xi, s] = _ade_rule(xi, l_sem[int(sig[s])], l_per, self.l_min, self.l_max)
        return out

    def eve_model(self, source: MarkovSource) -> EveModel:
        return EveModel(source, self.policy)


def make_eve_tracker(
    source: MarkovSource,
    bob: TimingPolicy | ADE,
    D: int,
    *,
    method: Method = "exact",
) -> EveTracker:
    """Eve's tracker against ``bob``: a fixed timing policy, or ADE with its Eve model.

    For ADE the tracker is also the public state from which Bob's own mode map is read
    (``tracker.epoch_joint`` / the mode map of the last epoch), so Bob and the aware Eve
    use one computation.
    """
    if isinstance(bob, TimingPolicy):
        return EveTracker(EveModel(source, bob), D, method=method)
    if not isinstance(bob, ADE):
        raise ValueError(f"bob must be a TimingPolicy or an ADE, got {type(bob).__name__}")
    if check_int(D, "D", low=0) != bob.D:
        raise ValueError(f"D must equal the ADE's own D={bob.D}, got {D}")
    model = bob.eve_model(source)
    if bob.eve == "naive":
        return EveTracker(model, D, method=method, on_impossible="blind")
    tables = bob.tables()

    def dynamics(tr: EveTracker, t: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        return bob.mode_map(tr), tables

    return EveTracker(model, D, method=method, on_impossible="raise", dynamics=dynamics, n_modes=2)


def ade_chooser(source: MarkovSource, ade: ADE) -> Callable[[Sequence[int], Sequence[int]], int]:
    """ADE as a history-dependent strategy: ``chooser(pull_times, received_states)``
    returns the next interval, replaying Alg. 1 (and Eve's public belief) on the history.

    Used to evaluate ADE exactly by enumeration (``goeformal.game``); the replay makes it
    a pure function of the history.
    """

    def chooser(pull_times: Sequence[int], states: Sequence[int]) -> int:
        if len(pull_times) != len(states) or not pull_times or pull_times[0] != 0:
            raise ValueError("pull_times and states must be equally long and start at step 0")
        tracker = make_eve_tracker(source, ade, ade.D, method=ade.method)
        tables = ade.tables()
        xi = 0
        for k, (t, s) in enumerate(zip(pull_times, states, strict=True)):
            if k > 0:
                for _ in range(t - pull_times[k - 1] - 1):
                    tracker.observe(False)
                tracker.observe(True)
            mm = ade.mode_map(tracker) if ade.eve == "naive" else tracker.last_mode_map
            xi = int(mm[xi, s])
        return int(tables[xi, states[-1]])

    return chooser
