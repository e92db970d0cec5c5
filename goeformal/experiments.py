"""Episodes, metrics, sweeps and the paper's experiments (Sec. IV, Figs. 2–7).

Every function is deterministic given its ``seed``: episode ``e`` of configuration
``c`` draws from ``numpy.random.default_rng([seed, c, e])``, so results do not depend
on the backend or on the number of workers.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from goeformal._validation import as_int_array, check_int, check_real
from goeformal.chains import MarkovSource, ThetaReading, paper_chain, sample_path
from goeformal.countermeasures import ADE, EveKind, make_eve_tracker
from goeformal.eavesdropping import Method, leakage_from_beliefs
from goeformal.scheduling import (
    DEFAULT_GAMMA,
    SchedulingProblem,
    TimingPolicy,
    best_periodic,
    optimal_timing,
    policy_metrics,
)

__all__ = [
    "BETAS",
    "THETAS",
    "Config",
    "EpisodeResult",
    "Setting",
    "fig7_table",
    "figure2_table",
    "figure3_table",
    "grid_table",
    "run_episodes",
    "simulate",
]

Backend = Literal["local", "dask"]
PolicyKind = Literal["pp", "mpi", "ade"]

#: Slack when comparing a leakage with ``L_max``: a leakage equal to ``L_max`` in exact
#: arithmetic (e.g. 0.6 reached by a belief of the same entropy) carries round-off of a few
#: ulps from the entropy sums, and must not count as "above".
LEAKAGE_ATOL = 1e-12

#: The paper's grid (Sec. IV): log2 θ in 0..7, β in 0.2..2.0.
THETAS: tuple[float, ...] = tuple(float(2**k) for k in range(8))
BETAS: tuple[float, ...] = tuple(round(0.2 * k, 1) for k in range(1, 11))


# --------------------------------------------------------------------------- simulation


@dataclass(frozen=True)
class EpisodeResult:
    """Per-step records of one episode and its summary metrics.

    ``eve_guess[n]`` is Eve's MAP guess of ``s(n)`` from the pulls up to ``n + D``
    (``-1`` for the last ``D`` steps); ``mode[n]`` is ADE's mode in force at ``n``
    (0 goal-oriented, 1 periodic; all 0 for a fixed policy).
    """

    states: NDArray[np.int64]
    estimates: NDArray[np.int64]
    pulls: NDArray[np.bool_]
    rewards: NDArray[np.float64]
    leakage: NDArray[np.float64]
    eve_guess: NDArray[np.int64]
    mode: NDArray[np.int64]
    D: int

    def summary(self, l_max: float | None = None) -> dict[str, float | None]:
        """Mean reward, η_B, η_E, mean/max leakage, transmission rate (and, given
        ``l_max``, the fraction of steps with leakage above it). ``eve_accuracy`` is
        ``None`` when no step is judged (``n_steps <= D``: Eve never saw ``D`` more steps);
        sweep configurations require ``n_steps > D`` so their tables are always defined."""
        judged = self.eve_guess >= 0
        out = {
            "mean_reward": float(self.rewards.mean()),
            "bob_accuracy": float(np.mean(self.estimates == self.states)),
            "eve_accuracy": (
                float(np.mean(self.eve_guess[judged] == self.states[judged]))
                if judged.any()
                else None
            ),
            "mean_leakage": float(self.leakage.mean()),
            "max_leakage": float(self.leakage.max()),
            "transmission_rate": float(self.pulls.mean()),
            "periodic_fraction": float(self.mode.mean()),
        }
        if l_max is not None:
            l_max = check_real(l_max, "l_max")
            out["above_lmax_fraction"] = float(np.mean(self.leakage > l_max + LEAKAGE_ATOL))
        return out


def simulate(
    source: MarkovSource,
    bob: TimingPolicy | ADE,
    n_steps: int,
    rng: np.random.Generator,
    *,
    beta: float,
    D: int,
    method: Method = "exact",
    states: NDArray[np.int64] | None = None,
) -> EpisodeResult:
    """Simulate one episode of ``n_steps`` steps (step 0 is a pull of ``s(0) ~ mu0``).

    Bob follows ``bob`` (a timing policy, e.g. MPI's or PP's, or ADE); Eve smooths the
    pull pattern exactly with the model matching ``bob`` (for ADE, ``bob.eve``) and her
    leakage ``L_E(n; D)`` is recorded at every step. ``states`` replays a given state
    path instead of sampling one (``rng`` is then unused), e.g. for exact enumeration.

    Examples
    --------
    >>> from goeformal.chains import MarkovSource
    >>> src = MarkovSource([[0.9, 0.1], [0.5, 0.5]])
    >>> ep = simulate(src, TimingPolicy([4, 1], 4), 20, np.random.default_rng(0),
    ...               beta=0.5, D=1)
    >>> ep.pulls[:10].astype(int).tolist()
    [1, 0, 0, 0, 1, 0, 0, 0, 1, 1]
    >>> s = ep.summary()
    >>> s["mean_reward"], s["bob_accuracy"], round(s["mean_leakage"], 4)
    (0.65, 0.85, 0.4337)
    """
    if not isinstance(source, MarkovSource):
        raise ValueError(f"source must be a MarkovSource, got {type(source).__name__}")
    if not isinstance(bob, TimingPolicy | ADE):
        raise ValueError(f"bob must be a TimingPolicy or an ADE, got {type(bob).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError("rng must be a numpy.random.Generator")
    n_steps = check_int(n_steps, "n_steps", low=1)
    beta = check_real(beta, "beta", low=0.0)
    D = check_int(D, "D", low=0)
    if isinstance(bob, ADE) and bob.D != D:
        raise ValueError(f"D must equal the ADE's own D={bob.D}, got {D}")
    pol = bob.policy if isinstance(bob, ADE) else bob
    if pol.n_states != source.n_states:
        raise ValueError("bob's policy and source have different numbers of states")
    t_max = pol.t_max
    est_table = source.matrix_powers(t_max).argmax(axis=2).T  # [s, Δ]
    if states is None:
        x = sample_path(source, n_steps, rng)
    else:
        x = as_int_array(states, "states", ndim=1)
        if x.shape != (n_steps,) or x.min() < 0 or x.max() >= source.n_states:
            raise ValueError(f"states must be {n_steps} state indices in 0..{source.n_states - 1}")
    tracker = make_eve_tracker(source, bob, D, method=method)
    H = source.stationary_entropy
    est = np.empty(n_steps, dtype=np.int64)
    pulls = np.zeros(n_steps, dtype=bool)
    rew = np.empty(n_steps)
    leak = np.empty(n_steps)
    guess = np.full(n_steps, -1, dtype=np.int64)
    mode = np.zeros(n_steps, dtype=np.int64)
    xi = 0
    next_pull = 0
    last_s = -1
    last_t = 0
    for n in range(n_steps):
        is_pull = n == next_pull
        if n > 0:
            tracker.observe(is_pull)
        if is_pull:
            s = int(x[n])
            last_s, last_t = s, n
            est[n] = s
            rew[n] = 1.0 - beta
            pulls[n] = True
            if isinstance(bob, ADE):
                mm = bob.mode_map(tracker) if bob.eve == "naive" else tracker.last_mode_map
                xi = int(mm[xi, s])
                tau = int(bob.tables()[xi, s])
            else:
                tau = int(bob.sigma[s])
            next_pull = n + tau
        else:
            est[n] = est_table[last_s, n - last_t]
            rew[n] = float(est[n] == x[n])
        mode[n] = xi
        bel = tracker.beliefs()
        leak[n] = leakage_from_beliefs(bel, H)
        if n >= D:
            guess[n - D] = int(np.argmax(bel[D]))
    return EpisodeResult(x, est, pulls, rew, leak, guess, mode, D)


# --------------------------------------------------------------------------- configurations


@dataclass(frozen=True)
class Setting:
    """One point of the paper's experiment space (Sec. IV)."""

    theta: float = 32.0
    beta: float = 1.0
    D: int = 5
    n_states: int = 30
    t_max: int = 10
    gamma: float = DEFAULT_GAMMA
    theta_reading: ThetaReading = "inverse"
    l_min: float = 0.4
    l_max: float = 0.6
    eve: EveKind = "naive"
    method: Method = "exact"
    #: A user's chain file (``MarkovSource.from_file``) instead of the paper's chain;
    #: ``theta``, ``n_states`` and ``theta_reading`` are then ignored.
    chain: str | None = None

    def __post_init__(self) -> None:
        # Validate only (the fields are kept as given: a Setting is a cache key).
        check_real(self.theta, "theta", low=0.0, low_open=True)
        check_real(self.beta, "beta", low=0.0)
        check_int(self.D, "D", low=0)
        check_int(self.n_states, "n_states", low=1)
        check_int(self.t_max, "t_max", low=1)
        check_real(self.gamma, "gamma", low=0.0, high=1.0, high_open=True)
        if self.theta_reading not in ("printed", "inverse"):
            raise ValueError(
                f"theta_reading must be 'printed' or 'inverse', got {self.theta_reading!r}"
            )
        lo = check_real(self.l_min, "l_min", low=0.0, high=1.0)
        hi = check_real(self.l_max, "l_max", low=0.0, high=1.0)
        if lo > hi:
            raise ValueError(f"l_min must be <= l_max, got l_min={lo}, l_max={hi}")
        if self.eve not in ("naive", "aware"):
            raise ValueError(f"eve must be 'naive' or 'aware', got {self.eve!r}")
        if self.method not in ("exact", "paper"):
            raise ValueError(f"method must be 'exact' or 'paper', got {self.method!r}")
        if self.chain is not None and not isinstance(self.chain, str | os.PathLike):
            raise ValueError(f"chain must be a file path or None, got {self.chain!r}")


@dataclass(frozen=True)
class Config:
    """A setting, a policy kind and an episode length."""

    setting: Setting
    policy: PolicyKind
    n_steps: int = 200

    def __post_init__(self) -> None:
        if not isinstance(self.setting, Setting):
            raise ValueError(f"setting must be a Setting, got {type(self.setting).__name__}")
        if self.policy not in ("pp", "mpi", "ade"):
            raise ValueError(f"policy must be 'pp', 'mpi' or 'ade', got {self.policy!r}")
        check_int(self.n_steps, "n_steps", low=1)
        if self.n_steps <= self.setting.D:
            raise ValueError(
                f"n_steps must be > D={self.setting.D} so that Eve's accuracy is defined, "
                f"got {self.n_steps}"
            )


@lru_cache(maxsize=256)
def _build(setting: Setting) -> tuple[MarkovSource, TimingPolicy, TimingPolicy]:
    # Pure function of a frozen setting; the cache only saves re-solving the MDP for
    # every episode of the same configuration.
    if setting.chain is not None:
        src = MarkovSource.from_file(setting.chain)
    else:
        src = paper_chain(setting.n_states, setting.theta, theta_reading=setting.theta_reading)
    prob = SchedulingProblem(src, setting.beta, setting.gamma, setting.t_max)
    mpi = optimal_timing(prob)
    pp, _ = best_periodic(prob)
    return src, mpi, pp


def bob_for(config: Config) -> tuple[MarkovSource, TimingPolicy | ADE]:
    """The source and Bob's strategy of a configuration."""
    st = config.setting
    src, mpi, pp = _build(st)
    if config.policy == "mpi":
        return src, mpi
    if config.policy == "pp":
        return src, pp
    if config.policy == "ade":
        return src, ADE(mpi, int(pp.sigma[0]), st.l_min, st.l_max, st.D, st.eve, st.method)
    raise ValueError(f"policy must be 'pp', 'mpi' or 'ade', got {config.policy!r}")


def _episode_chunk(chunk: list[tuple[Config, int, int, int]]) -> list[dict[str, float]]:
    return [_episode_task(t) for t in chunk]


def _episode_task(args: tuple[Config, int, int, int]) -> dict[str, float]:
    config, seed, c, e = args
    src, bob = bob_for(config)
    rng = np.random.default_rng([seed, c, e])
    st = config.setting
    res = simulate(src, bob, config.n_steps, rng, beta=st.beta, D=st.D, method=st.method)
    return res.summary(st.l_max)


def run_episodes(
    configs: Sequence[Config],
    n_episodes: int,
    seed: int,
    *,
    jobs: int = 1,
    backend: Backend = "local",
    scheduler: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[list[dict[str, float]]]:
    """Run ``n_episodes`` episodes of every configuration; ``out[c][e]`` is the summary
    of episode ``e`` of ``configs[c]``. Identical for any ``jobs`` and backend."""
    n_episodes = check_int(n_episodes, "n_episodes", low=1)
    jobs = check_int(jobs, "jobs", low=1)
    seed = check_int(seed, "seed", low=0)
    if isinstance(configs, Config | str) or not isinstance(configs, Iterable):
        raise ValueError(f"configs must be a sequence of Config, got {type(configs).__name__}")
    configs = list(configs)
    for cfg in configs:
        if not isinstance(cfg, Config):
            raise ValueError(f"configs must hold Config objects, got {type(cfg).__name__}")
    if backend not in ("local", "dask"):
        raise ValueError(f"backend must be 'local' or 'dask', got {backend!r}")
    if progress is not None and not callable(progress):
        raise ValueError(f"progress must be callable or None, got {type(progress).__name__}")
    tasks = [(cfg, seed, c, e) for c, cfg in enumerate(configs) for e in range(n_episodes)]
    flat: list[dict[str, float]] = []
    if backend == "dask":
        flat = _run_dask(tasks, scheduler)
        if progress:
            progress(len(tasks))
    elif backend == "local":
        if jobs == 1:
            for t in tasks:
                flat.append(_episode_task(t))
                if progress:
                    progress(1)
        else:
            size = max(1, len(tasks) // (8 * jobs))
            chunks = [tasks[i : i + size] for i in range(0, len(tasks), size)]
            pool = ProcessPoolExecutor(max_workers=jobs)
            try:
                # submit, not Executor.map: map's generator cancels the pending futures
                # when it is closed, and on Python 3.11 the pool's manager thread may be
                # setting a result on one of them at that moment; it then dies printing
                # "InvalidStateError: CANCELLED" over the user's Ctrl-C.
                futures = [pool.submit(_episode_chunk, chunk) for chunk in chunks]
                for fut in futures:
                    for r in fut.result():
                        flat.append(r)
                        if progress:
                            progress(1)
            except BaseException:
                # Ctrl-C (or a failed task): stop the workers instead of finishing every
                # queued chunk first, as a `with` block's shutdown(wait=True) would (minutes
                # on a large sweep). The manager thread then finds them dead, fails the
                # queued futures with BrokenProcessPool (never cancelled, see above) and
                # exits, so the join is quick.
                for proc in list((getattr(pool, "_processes", None) or {}).values()):
                    proc.terminate()
                pool.shutdown(wait=True)
                raise
            pool.shutdown()
    else:
        raise ValueError(f"backend must be 'local' or 'dask', got {backend!r}")
    return [flat[c * n_episodes : (c + 1) * n_episodes] for c in range(len(configs))]


def _run_dask(tasks: list[tuple[Config, int, int, int]], scheduler: str | None) -> list[dict]:
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the parallel extra
        raise ValueError("backend='dask' needs the 'parallel' extra (dask[distributed])") from exc
    if not scheduler:
        raise ValueError("scheduler: backend='dask' needs a scheduler address")
    with Client(scheduler) as client:
        futures = client.map(_episode_task, tasks, pure=False)
        return client.gather(futures)


# --------------------------------------------------------------------------- tables


def _check_base(base: object, name: str = "base") -> None:
    if not isinstance(base, Setting):
        raise ValueError(f"{name} must be a Setting, got {type(base).__name__}")


def _agg(rows: Iterable[dict[str, float]], key: str) -> tuple[float, float]:
    vals = np.array([r[key] for r in rows], dtype=float)
    return float(vals.mean()), float(vals.std(ddof=0))


def _summarise(
    configs: Sequence[Config], res: Sequence[Sequence[dict[str, float]]], n_episodes: int
) -> list[dict]:
    """One tidy row per configuration: its coordinates, then mean and std of each metric."""
    rows = []
    for cfg, eps in zip(configs, res, strict=True):
        st = cfg.setting
        row: dict = {"policy": cfg.policy, "theta": st.theta, "log2_theta": math.log2(st.theta),
                     "beta": st.beta, "D": st.D, "n_episodes": n_episodes,
                     "n_steps": cfg.n_steps}
        for k in METRICS:
            row[k], row[k + "_std"] = _agg(eps, k)
        rows.append(row)
    return rows


def figure2_table(
    thetas: Sequence[float] = THETAS,
    betas: Sequence[float] = BETAS,
    base: Setting = Setting(),
) -> list[dict[str, float]]:
    """Fig. 2: ``H(τ)`` and transmission probability of the MPI schedule over the grid
    (exact, from the induced chain of received states), with the MPI and best-PP
    long-run rewards."""
    _check_base(base)
    rows = []
    for th in thetas:
        for b in betas:
            st = replace(base, theta=th, beta=b)
            src, mpi, pp = _build(st)
            prob = SchedulingProblem(src, b, st.gamma, st.t_max)
            m = policy_metrics(prob, mpi)
            pm = policy_metrics(prob, pp)
            rows.append(
                {
                    "theta": th,
                    "log2_theta": math.log2(th),
                    "beta": b,
                    "theta_reading": st.theta_reading,
                    "entropy_tau": m.entropy_tau,
                    "transmission_rate": m.transmission_rate,
                    "mpi_average_reward": m.average_reward,
                    "pp_average_reward": pm.average_reward,
                    "pp_period": int(pp.sigma[0]),
                    "mpi_discounted": m.discounted_value,
                    "pp_discounted": pm.discounted_value,
                }
            )
    return rows


def figure3_table(setting: Setting = Setting(), n_steps: int = 200, seed: int = 0) -> list[dict]:
    """Fig. 3: leakage over one episode for PP, MPI and ADE (same state path)."""
    _check_base(setting, "setting")
    n_steps = check_int(n_steps, "n_steps", low=1)
    seed = check_int(seed, "seed", low=0)
    rows = []
    for kind in ("pp", "mpi", "ade"):
        src, bob = bob_for(Config(setting, kind, n_steps))  # type: ignore[arg-type]
        res = simulate(
            src, bob, n_steps, np.random.default_rng([seed, 3]), beta=setting.beta,
            D=setting.D, method=setting.method,
        )
        for n in range(n_steps):
            rows.append({"policy": kind, "step": n, "leakage": float(res.leakage[n]),
                         "mode": int(res.mode[n]), "pull": bool(res.pulls[n])})
    return rows


METRICS = ("mean_leakage", "mean_reward", "bob_accuracy", "eve_accuracy", "max_leakage",
           "transmission_rate", "periodic_fraction", "above_lmax_fraction")


def grid_table(
    n_episodes: int,
    n_steps: int,
    seed: int,
    *,
    thetas: Sequence[float] = THETAS,
    betas: Sequence[float] = BETAS,
    policies: Sequence[PolicyKind] = ("pp", "mpi", "ade"),
    base: Setting = Setting(),
    jobs: int = 1,
    backend: Backend = "local",
    scheduler: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[dict]:
    """Figs. 4–6: mean (and std over episodes) of every metric per grid point and policy."""
    _check_base(base)
    configs = [
        Config(replace(base, theta=th, beta=b), pol, n_steps)
        for pol in policies for th in thetas for b in betas
    ]
    res = run_episodes(configs, n_episodes, seed, jobs=jobs, backend=backend,
                       scheduler=scheduler, progress=progress)
    return _summarise(configs, res, n_episodes)


def fig7_table(
    n_episodes: int,
    n_steps: int,
    seed: int,
    *,
    delays: Sequence[int] = (1, 5, 10, 15),
    base: Setting = Setting(),
    jobs: int = 1,
    backend: Backend = "local",
    scheduler: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[dict]:
    """Fig. 7: mean ± std over episodes of leakage and reward for each ``D``."""
    _check_base(base)
    configs = [Config(replace(base, D=d), pol, n_steps)
               for d in delays for pol in ("pp", "mpi", "ade")]
    res = run_episodes(configs, n_episodes, seed, jobs=jobs, backend=backend,
                       scheduler=scheduler, progress=progress)
    return _summarise(configs, res, n_episodes)


def setting_dict(st: Setting) -> dict:
    return asdict(st)


