"""Eve, the timing eavesdropper (Sec. III-A of the paper).

Eve sees only *when* Bob pulls. Her observation up to step ``n`` is the boolean pull
pattern ``y(0..n)`` (``y(0) = 1``: Bob pulls at step 0, see ``docs/model.md``).

Two exact views of her inference problem are implemented and tested against each other
and against brute-force enumeration:

* **per step** (:func:`per_step_hmm`): the HMM on ``z(n) = (s(n), c(n))`` where ``c(n)`` is
  the number of steps until Bob's next pull. Its emission ``y(n) = [c(n) = 0]`` is a
  deterministic function of the hidden state, and it has ``|S| T_max`` states (proof in
  ``proofs/per_step_hmm.md``). Used as the reference and exported to pomegranate.
* **per pull epoch** (:class:`EveTracker`, :func:`smooth`): the paper's recursion over the
  received states with ``P^τ``, plus what the paper drops: the silence since the last
  pull (``b_K(s) = [σ(s) > n - t_K]`` instead of uniform) and the exact bridge between
  epochs (pairwise epoch posterior divided by ``(P^τ)_{s', s''}``). This is the hot path:
  ``O(|S|^2)`` per epoch and per smoothed step.

``method="paper"`` keeps the paper's equations (uniform ``b_K``, product of epoch
marginals in between, blind propagation after the last pull) for comparison.
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import entr

from goeformal._validation import PROB_ATOL, _as_float_array, as_int_array, check_int
from goeformal.chains import _LN2, MarkovSource
from goeformal.scheduling import TimingPolicy

__all__ = [
    "BRUTE_FORCE_LIMIT",
    "EveModel",
    "EveTracker",
    "ImpossibleObservationError",
    "LeakageDistribution",
    "LeakageTrace",
    "PerStepHMM",
    "SmoothingResult",
    "brute_force_leakage",
    "brute_force_posteriors",
    "iter_leakage",
    "leakage_distribution",
    "leakage_from_beliefs",
    "leakage_trace",
    "per_step_forward_backward",
    "per_step_hmm",
    "smooth",
]

Method = Literal["exact", "paper"]
OnImpossible = Literal["raise", "blind"]

#: Largest number of trajectories |S|^(n+1) the brute-force oracle will enumerate
#: (about 160 MB of int8 paths at n = 8).
BRUTE_FORCE_LIMIT = 2_000_000


class ImpossibleObservationError(ValueError):
    """The pull pattern has probability zero under Eve's model.

    Attributes
    ----------
    step : int
        First step at which the pattern became impossible.
    """

    def __init__(self, step: int, detail: str) -> None:
        super().__init__(
            f"pulls: the observation at step {step} is impossible under Eve's model "
            f"({detail}); pass on_impossible='blind' for a mis-specified Eve"
        )
        self.step = step


@dataclass(frozen=True, eq=False)
class EveModel:
    """What Eve knows: the source ``(P, mu0)`` and Bob's timing policy ``σ``.

    Examples
    --------
    >>> from goeformal.chains import MarkovSource
    >>> from goeformal.scheduling import TimingPolicy
    >>> m = EveModel(MarkovSource([[0.9, 0.1], [0.2, 0.8]]), TimingPolicy([1, 2], 2))
    >>> m.n_states, m.t_max
    (2, 2)
    """

    source: MarkovSource
    policy: TimingPolicy

    def __post_init__(self) -> None:
        if not isinstance(self.source, MarkovSource):
            raise ValueError(f"source must be a MarkovSource, got {type(self.source).__name__}")
        if not isinstance(self.policy, TimingPolicy):
            raise ValueError(f"policy must be a TimingPolicy, got {type(self.policy).__name__}")
        if self.policy.n_states != self.source.n_states:
            raise ValueError(
                f"policy has {self.policy.n_states} states but source has {self.source.n_states}"
            )
        powers = self.source.matrix_powers(self.policy.t_max)
        powers.setflags(write=False)
        object.__setattr__(self, "_powers", powers)

    @property
    def n_states(self) -> int:
        return self.source.n_states

    @property
    def t_max(self) -> int:
        return self.policy.t_max

    @property
    def powers(self) -> NDArray[np.float64]:
        """``[P^0, ..., P^t_max]``."""
        return self._powers  # type: ignore[attr-defined]

    @property
    def mu_entropy(self) -> float:
        return self.source.stationary_entropy


# --------------------------------------------------------------------------- inputs


def _as_pulls(pulls: ArrayLike) -> NDArray[np.bool_]:
    try:
        arr = np.asarray(pulls)
    except (TypeError, ValueError) as exc:  # ragged nested sequences
        raise ValueError(f"pulls must be a 1-D array of booleans ({exc})") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"pulls must be a non-empty 1-D array, got shape {arr.shape}")
    if arr.dtype != bool:
        if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isin(arr, (0, 1))):
            raise ValueError("pulls must hold booleans or 0/1")
        arr = arr.astype(bool)
    if not arr[0]:
        raise ValueError("pulls[0] must be True: by convention Bob pulls at step 0")
    return arr


def _pull_value(y: object, step: int, name: str = "pulls") -> bool:
    """One pull indicator: a boolean or 0/1 (``numpy`` scalars included)."""
    if isinstance(y, bool | np.bool_):
        return bool(y)
    if isinstance(y, numbers.Real) and y in (0, 1):
        return bool(y)
    raise ValueError(f"{name} must hold booleans or 0/1, found {y!r} at step {step}")


def _check_model(model: object) -> None:
    if not isinstance(model, EveModel):
        raise ValueError(f"model must be an EveModel, got {type(model).__name__}")


def _check_choice(value: str, name: str, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _check_D(D: object) -> int:
    return check_int(D, "D", low=0)


def _normalise(v: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    z = float(v.sum())
    return v / z, z


# --------------------------------------------------------------------------- leakage


def leakage_from_beliefs(beliefs: ArrayLike, mu_entropy: float) -> float:
    """``L_E = max_d 1 - H(φ_E(n; d)) / H(μ)`` (eq. leakage; the paper's argmax means max).

    ``beliefs`` is ``(k, |S|)``, one row per delay ``d``. Can be negative when every belief
    is more uniform than ``μ`` (erratum 8).
    """
    if (
        isinstance(mu_entropy, bool)
        or not isinstance(mu_entropy, numbers.Real)
        or not 0 < mu_entropy < math.inf
    ):
        raise ValueError(
            f"mu_entropy must be a finite number > 0, got {mu_entropy!r}: the leakage "
            "1 - H(phi)/H(mu) is undefined for a chain whose stationary law mu is a point mass "
            "(H(mu) = 0, e.g. a one-state chain or one absorbing state); Eve's posteriors "
            "(smooth) are still defined"
        )
    if isinstance(beliefs, np.ndarray) and beliefs.dtype == np.float64:
        b = np.atleast_2d(beliefs)  # hot path (every step of every episode): no copy
    else:
        b = np.atleast_2d(_as_float_array(beliefs, "beliefs"))
    if b.ndim != 2 or b.size == 0:
        raise ValueError(f"beliefs must be a non-empty (k, |S|) array, got shape {b.shape}")
    # min() >= 0 is False for NaN too; an infinite entry fails the row sums
    if not b.min() >= 0 or not np.abs(b.sum(axis=1) - 1.0).max() <= PROB_ATOL:
        raise ValueError(
            "beliefs: every row must be a probability vector (finite, >= 0, sums to 1)"
        )
    h = entr(b).sum(axis=1) / _LN2
    with np.errstate(over="ignore"):
        out = float(np.max(1.0 - h / mu_entropy))
    if not math.isfinite(out):
        raise ValueError(f"mu_entropy={mu_entropy!r} is too small: the leakage overflows float64")
    return out


# --------------------------------------------------------------------------- per-step HMM


@dataclass(frozen=True)
class PerStepHMM:
    """The exact per-step HMM of Eve's view.

    Hidden state ``z = x * t_max + c`` encodes ``(s = x, c = steps until the next pull)``,
    ``c in 0..t_max-1``; ``emission[z, y]`` is 1 for ``y = [c = 0]``.
    """

    transition: NDArray[np.float64]
    start: NDArray[np.float64]
    emission: NDArray[np.float64]
    n_states: int
    t_max: int

    def state_of(self, z: int) -> tuple[int, int]:
        return divmod(z, self.t_max)

    def marginal_matrix(self) -> NDArray[np.float64]:
        """``(|Z|, |S|)`` 0/1 matrix summing hidden states into source states."""
        return np.kron(np.eye(self.n_states), np.ones((self.t_max, 1)))

    def to_pomegranate(self):  # -> pomegranate.hmm.DenseHMM (optional dependency)
        """This HMM as a ``pomegranate.hmm.DenseHMM`` (the ``hmm`` extra: torch + pomegranate).

        One ``Categorical`` emission over ``y in {0, 1}`` per hidden state, dense edges
        ``transition``, starts ``start`` and all end probabilities 1 (no end constraint), so
        ``predict_proba`` on ``pulls[None, :, None]`` gives the posteriors over ``z`` and
        ``log_probability`` the log-likelihood of the pulls. The tensors are float64; set
        ``torch.set_default_dtype(torch.float64)`` as well, since pomegranate creates its
        own work tensors in the default dtype (float32 agrees with :func:`smooth` to only
        ~1e-7). An independent implementation for cross-checks, not for the hot path: it
        needs ``steps x (|S| T_max)^2`` work per pass.
        """
        try:
            import torch
            from pomegranate.distributions import Categorical
            from pomegranate.hmm import DenseHMM
        except ImportError as exc:  # pragma: no cover - depends on the installed extras
            raise ImportError(
                f"to_pomegranate needs the hmm extra (pip install 'goeformal[hmm]'): {exc}"
            ) from exc
        f64 = torch.float64
        dists = [
            Categorical(torch.tensor(self.emission[z][None, :], dtype=f64))
            for z in range(self.start.size)
        ]
        return DenseHMM(
            dists,
            edges=torch.tensor(self.transition, dtype=f64),
            starts=torch.tensor(self.start, dtype=f64),
            ends=torch.ones(self.start.size, dtype=f64),
        )


def per_step_hmm(model: EveModel) -> PerStepHMM:
    """Build the exact per-step HMM ``z(n) = (s(n), c(n))`` (module docstring)."""
    _check_model(model)
    S, T = model.n_states, model.t_max
    P, sig = model.source.P, model.policy.sigma
    A = np.zeros((S * T, S * T))
    for x in range(S):
        for c in range(T):
            nxt = (sig[x] - 1) if c == 0 else c - 1
            A[x * T + c, np.arange(S) * T + nxt] = P[x]
    start = np.zeros(S * T)
    start[np.arange(S) * T] = model.source.mu0
    E = np.zeros((S * T, 2))
    E[:, 0] = 1.0
    E[np.arange(S) * T, 0] = 0.0
    E[np.arange(S) * T, 1] = 1.0
    return PerStepHMM(A, start, E, S, T)


def per_step_forward_backward(
    hmm: PerStepHMM, pulls: ArrayLike
) -> tuple[NDArray[np.float64], float]:
    """Scaled forward–backward on the per-step HMM (dense; the reference implementation).

    Returns ``(posteriors, loglik)``: ``posteriors[m, s] = Pr(s(m) = s | y(0..n))`` and the
    log-likelihood of the pattern. Raises :class:`ImpossibleObservationError`.
    """
    if not isinstance(hmm, PerStepHMM):
        raise ValueError(f"hmm must be a PerStepHMM (see per_step_hmm), got {type(hmm).__name__}")
    y = _as_pulls(pulls).astype(int)
    n = y.size
    Z = hmm.start.size
    alpha = np.empty((n, Z))
    scale = np.empty(n)
    a = hmm.start * hmm.emission[:, y[0]]
    for t in range(n):
        if t > 0:
            a = (alpha[t - 1] @ hmm.transition) * hmm.emission[:, y[t]]
        z = a.sum()
        if z <= 0:
            raise ImpossibleObservationError(t, "zero forward probability")
        alpha[t], scale[t] = a / z, z
    beta = np.ones(Z)
    post = np.empty((n, Z))
    post[-1] = alpha[-1]
    for t in range(n - 2, -1, -1):
        beta = hmm.transition @ (hmm.emission[:, y[t + 1]] * beta) / scale[t + 1]
        post[t] = alpha[t] * beta
    marg = post @ hmm.marginal_matrix()
    marg /= marg.sum(axis=1, keepdims=True)
    return marg, float(np.log(scale).sum())


# --------------------------------------------------------------------------- epoch tracker

#: A callback giving, when a pull happens at step ``t``, the hidden-mode dynamics of the
#: new epoch: ``(mode_map, tau_table)``, where ``mode_map[ξ_prev, s]`` is the new mode when
#: the previous mode was ``ξ_prev`` and ``s`` is received, and ``tau_table[ξ, s]`` is the
#: interval to the next pull in mode ``ξ``. Used by the ADE-aware Eve; the default is one
#: mode with ``tau_table = σ``.
EpochDynamics = Callable[["EveTracker", int], tuple[NDArray[np.int64], NDArray[np.int64]]]


@dataclass
class _Epoch:
    t: int
    f: NDArray[np.float64]  # (M, S) filter at the pull, normalised
    tau_table: NDArray[np.int64]  # (M, S)
    mode_map: NDArray[np.int64]  # (M_prev, S) -> mode of this epoch
    blind: bool = False  # timing of the interval after this pull is ignored
    tau_next: int | None = None


class EveTracker:
    """Eve's online, exact smoother over pull epochs.

    Feed it one step at a time with :meth:`observe`; :meth:`beliefs` returns
    ``φ_E(n; d)`` for ``d = 0..min(D, n)`` at the current step ``n``. Memory is bounded in
    ``D``, ``|S|`` and ``t_max``: only the epochs that can still hold a step in the
    window ``[n - D, n]`` are kept.

    Parameters
    ----------
    model : EveModel
    D : int
        Largest delay of interest.
    method : {"exact", "paper"}
    on_impossible : {"raise", "blind"}
        What to do with a pull pattern of probability zero under the model: raise
        :class:`ImpossibleObservationError`, or (mis-specified Eve) ignore the timing of
        that interval and update blindly with ``P^τ``.
    dynamics : callable, optional
        Hidden-mode dynamics (see :data:`EpochDynamics`).
    n_modes : int
        Number of hidden modes ``M`` used by ``dynamics``.
    """

    def __init__(
        self,
        model: EveModel,
        D: int,
        *,
        method: Method = "exact",
        on_impossible: OnImpossible = "raise",
        dynamics: EpochDynamics | None = None,
        n_modes: int = 1,
    ) -> None:
        if not isinstance(model, EveModel):
            raise ValueError(f"model must be an EveModel, got {type(model).__name__}")
        _check_choice(method, "method", ("exact", "paper"))
        _check_choice(on_impossible, "on_impossible", ("raise", "blind"))
        self.model = model
        self.D = _check_D(D)
        self.method = method
        self.on_impossible = on_impossible
        self.n_modes = check_int(n_modes, "n_modes", low=1)
        if dynamics is not None and not callable(dynamics):
            raise ValueError(f"dynamics must be callable or None, got {type(dynamics).__name__}")
        self._dynamics = dynamics
        self._P = model.powers
        self._S = model.n_states
        self.n = 0
        self._loglik_epochs = 0.0
        self.blind_steps: list[int] = []
        joint = np.zeros((self.n_modes, self._S))
        joint[0] = model.source.mu0
        self._epochs: deque[_Epoch] = deque()
        self._install_epoch(0, joint)

    # -- dynamics ---------------------------------------------------------------------
    def _install_epoch(self, t: int, joint: NDArray[np.float64]) -> None:
        """Append the epoch of a pull at ``t``; ``joint[ξ_prev, s]`` is the normalised law of
        (previous mode, received state). The dynamics callback sees the tracker with a
        provisional last epoch (all mass in mode 0, intervals ``σ``), whose marginal over
        states is already exact, and returns the epoch's mode map and intervals."""
        M, S = self.n_modes, self._S
        mode_map = np.zeros((M, S), dtype=np.int64)
        tau_table = np.tile(self.model.policy.sigma, (M, 1))
        f = np.zeros((M, S))
        f[0] = joint.sum(axis=0)
        self._epochs.append(_Epoch(t, f, tau_table, mode_map))
        if self._dynamics is None:
            return
        mode_map, tau_table = self._dynamics(self, t)
        mode_map = np.asarray(mode_map, dtype=np.int64)
        tau_table = np.asarray(tau_table, dtype=np.int64)
        if mode_map.shape != (M, S) or tau_table.shape != (M, S):
            raise ValueError(f"dynamics must return two arrays of shape ({M}, {S})")
        if mode_map.min() < 0 or mode_map.max() >= M:
            raise ValueError(f"dynamics: modes must lie in 0..{M - 1}")
        if tau_table.min() < 1 or tau_table.max() > self.model.t_max:
            raise ValueError(f"dynamics: intervals must lie in 1..{self.model.t_max}")
        f = np.zeros((M, S))
        for xi_prev in range(M):
            np.add.at(f, (mode_map[xi_prev], np.arange(S)), joint[xi_prev])
        self._epochs[-1] = _Epoch(t, f, tau_table, mode_map)

    def clone(
        self, *, tau_table: ArrayLike | None = None, on_impossible: OnImpossible | None = None
    ) -> EveTracker:
        """An independent copy without dynamics (for Bob's "what if" predictions), with the
        last epoch's intervals optionally replaced by ``tau_table`` (``(M, S)``)."""
        new = object.__new__(EveTracker)
        new.__dict__.update(self.__dict__)
        new._dynamics = None
        if on_impossible is not None:
            _check_choice(on_impossible, "on_impossible", ("raise", "blind"))
            new.on_impossible = on_impossible
        new.blind_steps = list(self.blind_steps)
        new._epochs = deque(
            _Epoch(e.t, e.f, e.tau_table, e.mode_map, e.blind, e.tau_next) for e in self._epochs
        )
        if tau_table is not None:
            shape = new._epochs[-1].f.shape
            tt = as_int_array(np.atleast_2d(tau_table), "tau_table", ndim=2, low=1,
                              high=self.model.t_max)
            if tt.shape[0] not in (1, shape[0]) or tt.shape[1] != shape[1]:
                raise ValueError(f"tau_table must have shape {shape} (or (1, {shape[1]})), "
                                 f"got {tt.shape}")
            new._epochs[-1].tau_table = np.broadcast_to(tt, shape)
        return new

    @property
    def loglik(self) -> float:
        """``log Pr(y(0..n))`` under the model, the silence since the last pull included
        (intervals handled blindly contribute nothing)."""
        last = self._epochs[-1]
        if last.blind:
            return self._loglik_epochs
        return self._loglik_epochs + math.log(float(last.f[last.tau_table > self.n - last.t].sum()))

    @property
    def last_pull(self) -> int:
        return self._epochs[-1].t

    @property
    def epoch_filter(self) -> NDArray[np.float64]:
        """Marginal ``f_K`` over states of the last epoch's filter (read-only copy)."""
        return self._epochs[-1].f.sum(axis=0)

    @property
    def last_mode_map(self) -> NDArray[np.int64]:
        """Mode map ``[ξ_prev, s] -> ξ`` of the last epoch (from the dynamics)."""
        return self._epochs[-1].mode_map.copy()

    @property
    def epoch_joint(self) -> NDArray[np.float64]:
        """The last epoch's ``(M, S)`` filter over (mode, received state)."""
        return self._epochs[-1].f.copy()

    # -- update -----------------------------------------------------------------------
    def _impossible(self, detail: str) -> None:
        if self.on_impossible == "raise":
            raise ImpossibleObservationError(self.n, detail)
        self.blind_steps.append(self.n)

    def observe(self, pull: bool) -> None:
        """Advance one step: ``pull`` says whether Bob pulled at the new step ``n``."""
        pull = _pull_value(pull, self.n + 1, "pull")
        self.n += 1
        last = self._epochs[-1]
        u = self.n - last.t
        if not pull:
            if not last.blind and not (last.f[last.tau_table > u] > 0).any():
                self._impossible(f"no pull for {u} steps after step {last.t}")
                last.blind = True
            self._prune()
            return
        if u > self.model.t_max:
            # Even a blind Eve cannot use P^u beyond t_max from the stored powers.
            raise ImpossibleObservationError(
                self.n, f"interval {u} exceeds t_max={self.model.t_max}"
            )
        e = last.f * (last.tau_table == u)
        if not last.blind and not (e > 0).any():
            self._impossible(f"interval {u} after step {last.t} has probability 0")
            last.blind = True
        if last.blind:
            e = last.f
        z = float(e.sum())
        self._loglik_epochs += math.log(z) if not last.blind else 0.0
        last.tau_next = u
        joint = (e / z) @ self._P[u]  # (M_prev, S): prev mode x new state
        self._install_epoch(self.n, joint)
        self._prune()

    def _prune(self) -> None:
        lo = self.n - self.D
        while len(self._epochs) >= 2 and self._epochs[1].t <= lo:
            self._epochs.popleft()

    # -- smoothing --------------------------------------------------------------------
    def _last_powers(self, ells: NDArray[np.int64]) -> NDArray[np.float64]:
        """``P^ℓ`` for the consecutive ``ells`` of the last epoch. A blind Eve can sit in a
        silence longer than ``t_max``, beyond the stored powers: extend them then."""
        if ells.size == 0 or ells[-1] <= self.model.t_max:
            return self._P[ells]
        P1 = self.model.source.P
        out = np.empty((ells.size, self._S, self._S))
        out[0] = np.linalg.matrix_power(P1, int(ells[0]))
        for i in range(1, ells.size):
            out[i] = out[i - 1] @ P1
        return out

    def _mask(self, ep: _Epoch, u: int | None) -> NDArray[np.float64]:
        """Emission likelihood of the interval after ``ep``: ``[τ = τ_next]`` or, for the
        last epoch, ``[τ > u]`` (the silence); all ones if blind."""
        if ep.blind:
            return np.ones_like(ep.f)
        if ep.tau_next is not None:
            return (ep.tau_table == ep.tau_next).astype(float)
        return (ep.tau_table > u).astype(float)

    def beliefs(self) -> NDArray[np.float64]:
        """``φ_E(n; d)`` for ``d = 0..min(D, n)``, shape ``(min(D, n) + 1, |S|)``."""
        n, D = self.n, min(self.D, self.n)
        out = np.empty((D + 1, self._S))
        eps = list(self._epochs)
        K = len(eps) - 1
        lo = n - D
        P = self._P
        M = self.n_modes
        if self.method == "paper":
            return self._beliefs_paper(eps, out, lo)
        # epoch K: m in [t_K, n], φ ∝ sum_ξ (f_K * mask_K)[ξ] @ P^ℓ
        last = eps[K]
        u = n - last.t
        mask = self._mask(last, u)
        g = (last.f * mask).sum(axis=0)
        m0 = max(last.t, lo)
        ells = np.arange(m0 - last.t, u + 1)
        rows = g @ self._last_powers(ells)  # (len, S)
        out[n - (last.t + ells)] = rows / rows.sum(axis=1, keepdims=True)
        b = mask  # backward message at epoch K, (M, S)
        for k in range(K - 1, -1, -1):
            ep, nxt = eps[k], eps[k + 1]
            tau = int(ep.tau_next)  # type: ignore[arg-type]
            e = self._mask(ep, None)
            # b̃[ξ, s''] = b_{k+1}[mode_{k+1}(ξ, s''), s''] (b itself with one mode)
            btil = b if M == 1 else np.take_along_axis(b, nxt.mode_map, axis=0)
            m0 = max(ep.t, lo)
            if m0 < nxt.t:
                ells = np.arange(m0 - ep.t, tau)
                fe = ep.f * e  # (M, S)
                if M == 1:
                    rows = (fe[0] @ P[ells]) * (P[tau - ells] @ btil[0])  # (L, S)
                else:
                    left = np.einsum("ms,lsx->mlx", fe, P[ells])  # (M, L, S)
                    right = np.einsum("lxy,my->mlx", P[tau - ells], btil)  # (M, L, S)
                    rows = (left * right).sum(axis=0)
                out[n - (ep.t + ells)] = rows / rows.sum(axis=1, keepdims=True)
            b = e * (btil @ P[tau].T)
            b /= b.max()
        return out

    def _beliefs_paper(
        self, eps: list[_Epoch], out: NDArray[np.float64], lo: int
    ) -> NDArray[np.float64]:
        n = self.n
        P = self._P
        K = len(eps) - 1
        # backward with uniform b_K, epoch posteriors φ_k ∝ f_k b_k (paper's eqs.)
        phis: list[NDArray[np.float64]] = [np.empty(0)] * (K + 1)
        b = np.ones_like(eps[K].f)
        phis[K] = _normalise((eps[K].f * b).sum(axis=0))[0]
        for k in range(K - 1, -1, -1):
            ep, nxt = eps[k], eps[k + 1]
            btil = np.take_along_axis(b, nxt.mode_map, axis=0)
            b = self._mask(ep, None) * (btil @ P[int(ep.tau_next)].T)  # type: ignore[arg-type]
            b /= b.max()
            phis[k] = _normalise((ep.f * b).sum(axis=0))[0]
        last = eps[K]
        ells = np.arange(max(last.t, lo) - last.t, n - last.t + 1)
        rows = phis[K] @ self._last_powers(ells)  # blind propagation after the last pull
        out[n - (last.t + ells)] = rows / rows.sum(axis=1, keepdims=True)
        for k in range(K):
            ep = eps[k]
            tau = int(ep.tau_next)  # type: ignore[arg-type]
            m0 = max(ep.t, lo)
            if m0 >= ep.t + tau:
                continue
            ells = np.arange(m0 - ep.t, tau)
            left = phis[k] @ P[ells]  # (L, S)
            right = np.einsum("lxy,y->lx", P[tau - ells], phis[k + 1])
            rows = left * right
            rows[ells == 0] = phis[k]  # at the pull itself the paper uses φ_k
            out[n - (ep.t + ells)] = rows / rows.sum(axis=1, keepdims=True)
        return out

    def leakage(self) -> float:
        """``L_E(n; D)`` at the current step."""
        return leakage_from_beliefs(self.beliefs(), self.model.mu_entropy)


# --------------------------------------------------------------------------- batch API


@dataclass(frozen=True)
class LeakageTrace:
    """``L_E(n; D)`` for every step of an episode, with Eve's delayed MAP guesses.

    ``guess[n]`` is ``argmax φ_E(n + D; D)``, Eve's guess of ``s(n)`` after ``D`` more
    steps (``-1`` for the last ``D`` steps, which she has not finished observing).
    """

    leakage: NDArray[np.float64]
    guess: NDArray[np.int64]
    loglik: float
    blind_steps: tuple[int, ...]
    D: int
    method: str


def iter_leakage(
    model: EveModel,
    pulls: Iterable[bool],
    D: int,
    *,
    method: Method = "exact",
    on_impossible: OnImpossible = "raise",
) -> Iterator[tuple[float, int]]:
    """Stream ``(L_E(n; D), guess)`` for ``n = 0, 1, ...`` from an iterable of pulls.

    ``guess`` is Eve's MAP guess of ``s(n - D)`` (``-1`` while ``n < D``). Memory is
    bounded in ``D``, ``|S|`` and ``t_max`` whatever the length of ``pulls``, which may be
    a generator (e.g. a 10^6-step episode never held in memory).
    """
    try:
        it = iter(pulls)
    except TypeError:
        raise ValueError(
            f"pulls must be an iterable of booleans, got {type(pulls).__name__}"
        ) from None
    try:
        first = next(it)
    except StopIteration:
        raise ValueError("pulls must be non-empty") from None
    if not _pull_value(first, 0):
        raise ValueError("pulls[0] must be True: by convention Bob pulls at step 0")
    tracker = EveTracker(model, D, method=method, on_impossible=on_impossible)
    H = model.mu_entropy
    D = tracker.D
    n = 0
    while True:
        bel = tracker.beliefs()
        yield leakage_from_beliefs(bel, H), (int(np.argmax(bel[D])) if n >= D else -1)
        try:
            y = next(it)
        except StopIteration:
            return
        tracker.observe(_pull_value(y, n + 1))
        n += 1


def leakage_trace(
    model: EveModel,
    pulls: ArrayLike,
    D: int,
    *,
    method: Method = "exact",
    on_impossible: OnImpossible = "raise",
) -> LeakageTrace:
    """Eve's leakage ``L_E(n; D)`` at every step ``n`` of the pull pattern (eq. leakage).

    Streams through :class:`EveTracker`: memory is bounded in ``D``, ``|S|``, ``t_max``
    apart from the two output arrays.

    Examples
    --------
    >>> from goeformal.chains import MarkovSource
    >>> from goeformal.scheduling import TimingPolicy
    >>> src = MarkovSource([[0.1, 0.9], [0.9, 0.1]])
    >>> m = EveModel(src, TimingPolicy([1, 2], 2))
    >>> tr = leakage_trace(m, [1, 1, 0, 1], D=1)
    >>> tr.leakage.round(3).tolist()
    [0.0, 1.0, 1.0, 0.531]
    """
    y = _as_pulls(pulls)
    tracker = EveTracker(model, D, method=method, on_impossible=on_impossible)
    H = model.mu_entropy
    N = y.size
    L = np.empty(N)
    guess = np.full(N, -1, dtype=np.int64)
    for n in range(N):
        if n > 0:
            tracker.observe(bool(y[n]))
        bel = tracker.beliefs()
        L[n] = leakage_from_beliefs(bel, H)
        if n >= tracker.D:
            guess[n - tracker.D] = int(np.argmax(bel[tracker.D]))
    return LeakageTrace(L, guess, tracker.loglik, tuple(tracker.blind_steps), tracker.D, method)


@dataclass(frozen=True)
class SmoothingResult:
    """Fixed-interval smoothing ``Pr(s(m) | y(0..n))`` for every ``m <= n``.

    ``loglik`` (log-probability of the pattern) is the normaliser: the certificate that
    the posteriors come from a pattern the model can produce.
    """

    posteriors: NDArray[np.float64]
    loglik: float
    method: str


def smooth(
    model: EveModel,
    pulls: ArrayLike,
    *,
    method: Method = "exact",
    on_impossible: OnImpossible = "raise",
) -> SmoothingResult:
    """One smoothing pass: ``φ(m) = Pr(s(m) = . | y(0..n))`` for all ``m``, by the epoch
    forward–backward (``O(|S|^2)`` per epoch plus ``O(|S|^2)`` per in-between step).

    Examples
    --------
    >>> from goeformal.chains import MarkovSource
    >>> from goeformal.scheduling import TimingPolicy
    >>> m = EveModel(MarkovSource([[0.1, 0.9], [0.9, 0.1]]), TimingPolicy([1, 2], 2))
    >>> res = smooth(m, [1, 1, 0, 1])     # pulls at steps 0, 1 and 3
    >>> res.posteriors.round(3).tolist()
    [[1.0, 0.0], [0.0, 1.0], [0.9, 0.1], [0.18, 0.82]]
    >>> bool(np.allclose(res.posteriors, brute_force_posteriors(m, [1, 1, 0, 1])))
    True
    """
    y = _as_pulls(pulls)
    tracker = EveTracker(model, y.size, method=method, on_impossible=on_impossible)
    for v in y[1:]:
        tracker.observe(bool(v))
    post = tracker.beliefs()[::-1].copy()
    return SmoothingResult(post, tracker.loglik, method)


# --------------------------------------------------------------------------- brute force


def _enumerate_paths(model: EveModel, n: int) -> tuple[NDArray[np.int8], NDArray[np.float64]]:
    S = model.n_states
    count = S ** (n + 1)
    if count > BRUTE_FORCE_LIMIT:
        raise ValueError(
            f"pulls has n+1 = {n + 1} steps: brute force would enumerate |S|^(n+1) = "
            f"{S}^{n + 1} = {count} paths > BRUTE_FORCE_LIMIT={BRUTE_FORCE_LIMIT}; shorten "
            "pulls or use fewer states"
        )
    paths = np.array(list(itertools.product(range(S), repeat=n + 1)), dtype=np.int8)
    paths = paths.reshape(count, n + 1)
    P = model.source.P
    prob = model.source.mu0[paths[:, 0]].copy()
    for t in range(n):
        prob *= P[paths[:, t], paths[:, t + 1]]
    return paths, prob


def _paths_pulls(model: EveModel, paths: NDArray[np.int8]) -> NDArray[np.bool_]:
    sig = model.policy.sigma
    count, T = paths.shape
    pulls = np.zeros((count, T), dtype=bool)
    nxt = np.zeros(count, dtype=np.int64)
    for t in range(T):
        hit = nxt == t
        pulls[:, t] = hit
        nxt = np.where(hit, t + sig[paths[:, t]], nxt)
    return pulls


def brute_force_posteriors(model: EveModel, pulls: ArrayLike) -> NDArray[np.float64]:
    """Oracle: ``Pr(s(m) | y(0..n))`` for every ``m`` by enumerating all ``|S|^(n+1)``
    state paths, straight from the definition (no recursion shared with the smoother)."""
    _check_model(model)
    y = _as_pulls(pulls)
    n = y.size - 1
    paths, prob = _enumerate_paths(model, n)
    match = np.all(_paths_pulls(model, paths) == y, axis=1)
    w = prob * match
    z = w.sum()
    if z <= 0:
        raise ImpossibleObservationError(n, "no state path produces this pattern")
    S = model.n_states
    post = np.stack([np.bincount(paths[:, m], weights=w, minlength=S) for m in range(n + 1)])
    return post / z


def brute_force_leakage(model: EveModel, pulls: ArrayLike, D: int) -> float:
    """Oracle for ``L_E(n; D)`` at the last step of ``pulls``."""
    _check_model(model)
    D = _check_D(D)
    y = _as_pulls(pulls)
    post = brute_force_posteriors(model, y)
    n = y.size - 1
    rows = post[[n - d for d in range(min(D, n) + 1)]]
    return leakage_from_beliefs(rows, model.mu_entropy)


# --------------------------------------------------------------------------- distribution


@dataclass(frozen=True)
class LeakageDistribution:
    """Exact law of ``L_E(n; D)`` over all pull patterns of positive probability.

    ``patterns[i]`` (tuple of pull steps) has probability ``probs[i]`` and leakage
    ``values[i]``; :meth:`pmf` merges equal values.
    """

    patterns: tuple[tuple[int, ...], ...]
    probs: NDArray[np.float64]
    values: NDArray[np.float64]
    n: int
    D: int

    @property
    def mean(self) -> float:
        return float(self.probs @ self.values)

    def pmf(self, decimals: int = 12) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(support, mass)`` with values equal to ``decimals`` places merged."""
        key = np.round(self.values, decimals)
        support, inv = np.unique(key, return_inverse=True)
        return support, np.bincount(inv, weights=self.probs)

    def cdf(self, x: ArrayLike) -> NDArray[np.float64]:
        xs = np.asarray(x, dtype=float)
        if np.any(np.isnan(xs)):
            raise ValueError("x must not be NaN (the CDF of a NaN is undefined)")
        support, mass = self.pmf()
        cum = np.cumsum(mass)
        idx = np.searchsorted(support, xs, side="right")
        return np.where(idx > 0, cum[np.maximum(idx - 1, 0)], 0.0)


def _enumerate_patterns(model: EveModel, n: int, limit: int) -> list[tuple[tuple[int, ...], float]]:
    """All pull patterns on ``0..n`` with their exact probabilities (DFS over epochs)."""
    P, sig = model.powers, model.policy.sigma
    out: list[tuple[tuple[int, ...], float]] = []
    stack: list[tuple[tuple[int, ...], NDArray[np.float64]]] = [((0,), model.source.mu0.copy())]
    while stack:
        times, f = stack.pop()  # f: unnormalised joint of the last received state
        t = times[-1]
        for tau in np.unique(sig[f > 0]):
            tau = int(tau)
            if t + tau > n:
                continue
            e = f * (sig == tau)
            stack.append(((*times, t + tau), e @ P[tau]))
        p_silent = float(f[sig > n - t].sum())
        if p_silent > 0:
            out.append((times, p_silent))
            if len(out) > limit:
                raise ValueError(
                    f"more than limit={limit} pull patterns up to n={n}; lower n or raise limit"
                )
    return out


def leakage_distribution(
    model: EveModel, n: int, D: int, *, method: Method = "exact", limit: int = 200_000
) -> LeakageDistribution:
    """Exact distribution of ``L_E(n; D)`` over Eve's observations (tiny chains).

    Enumerates every pull pattern of positive probability on steps ``0..n`` together
    with its exact probability, and evaluates the leakage of each with the smoother.

    Examples
    --------
    >>> from goeformal.chains import MarkovSource
    >>> from goeformal.scheduling import TimingPolicy
    >>> m = EveModel(MarkovSource([[0.1, 0.9], [0.9, 0.1]]), TimingPolicy([1, 2], 2))
    >>> dist = leakage_distribution(m, n=3, D=1)
    >>> dist.patterns
    ((0, 2), (0, 2, 3), (0, 1, 3), (0, 1, 2), (0, 1, 2, 3))
    >>> dist.probs.round(3).tolist()
    [0.41, 0.09, 0.45, 0.045, 0.005]
    >>> support, mass = dist.pmf()
    >>> support.round(3).tolist(), mass.round(3).tolist(), round(dist.mean, 4)
    ([0.531, 1.0], [0.45, 0.55], 0.789)
    """
    _check_model(model)
    n = check_int(n, "n", low=0)
    D = _check_D(D)
    limit = check_int(limit, "limit", low=1)
    _check_choice(method, "method", ("exact", "paper"))
    pats = _enumerate_patterns(model, n, limit)
    probs = np.array([p for _, p in pats])
    values = np.empty(len(pats))
    for i, (times, _) in enumerate(pats):
        y = np.zeros(n + 1, dtype=bool)
        y[list(times)] = True
        values[i] = leakage_trace(model, y, D, method=method).leakage[-1]
    return LeakageDistribution(tuple(t for t, _ in pats), probs, values, n, D)
