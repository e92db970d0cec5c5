"""Integration tests of the simulator and the paper's experiments (issue: reproduction).

Statements about random episodes hold on every one of several seeds, or are statistical
with their standard error; the exact figures (Fig. 2) are recomputed here from the
definitions: an own value iteration for σ and an own per-step chain for H(τ) and the rate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from goeformal.countermeasures import ADE
from goeformal.errors import InvalidArgument
from goeformal.scheduling import TimingPolicy
from goeformal.studies.episodes import (
    Config,
    EpisodeResult,
    Setting,
    bob_for,
    fig7_table,
    figure2_table,
    grid_table,
    run_episodes,
    setting_baselines,
    simulate,
    simulate_config,
)

SETTING = Setting()  # β = 1, θ = 32 (inverse reading), D = 5, L_min/L_max = 0.4/0.6
N_SEEDS = 10  # independent episodes per policy; paired: the same state path for each


def _simulate(kind: str, steps: int, rng: np.random.Generator, setting: Setting = SETTING):
    src, bob = bob_for(Config(setting, policy=kind, n_steps=steps))  # type: ignore[arg-type]
    if isinstance(bob, ADE):  # ADE owns Eve's D and smoother
        return simulate(src, bob, steps, rng, beta=setting.beta)
    return simulate(src, bob, steps, rng, beta=setting.beta, D=setting.D,
                    smoother=setting.smoother)


def _episodes(kind: str, n: int = N_SEEDS, steps: int = 200, setting: Setting = SETTING):
    return [
        _simulate(kind, steps, np.random.default_rng([11, e]), setting).summary(setting.l_max)
        for e in range(n)
    ]


@pytest.fixture(scope="module")
def fig3_runs():
    return {k: _episodes(k) for k in ("pp", "mpi", "ade")}


def test_periodic_polling_leaks_nothing(fig3_runs):
    # μ0 = μ and the pattern is deterministic: Eve's beliefs are exactly μ (Theorem 2)
    for s in fig3_runs["pp"]:
        assert abs(s["max_leakage"]) < 1e-9


def test_mpi_leaks_more_than_ade(fig3_runs):
    # on every seed (the same state path for both), not only on average
    for mpi, ade in zip(fig3_runs["mpi"], fig3_runs["ade"], strict=True):
        assert mpi["mean_leakage"] > ade["mean_leakage"] + 0.2


def test_ade_keeps_leakage_below_lmax_far_more_often_than_mpi(fig3_runs):
    for mpi, ade in zip(fig3_runs["mpi"], fig3_runs["ade"], strict=True):
        assert ade["above_lmax_fraction"] < 0.5 * mpi["above_lmax_fraction"]


def _paired(runs: dict, a: str, b: str) -> tuple[float, float]:
    """Mean and standard error of the per-seed reward difference a - b."""
    d = np.array([x["mean_reward"] - y["mean_reward"] for x, y in zip(runs[a], runs[b],
                                                                        strict=True)])
    return float(d.mean()), float(d.std(ddof=1)) / math.sqrt(d.size)


def test_rewards_order_pp_ade_mpi(fig3_runs):
    """Reward: PP <= ADE <= MPI (Figs. 5-6).

    * PP < MPI exactly: the long-run average rewards of the two schedules (no sampling);
    * ADE < MPI: the per-seed difference MPI - ADE (same state path) is positive by more
      than 4 standard errors over the seeds; ADE pays for its privacy in reward;
    * PP <= ADE: ADE is not worse than PP beyond sampling noise (one-sided, 4 standard
      errors); on this setting ADE is periodic most of the time, so its long-run reward is
      close to PP's and a strict order could not be claimed from 10 episodes.
    """
    bl = setting_baselines(SETTING)
    assert bl.mpi_metrics.average_reward > bl.pp_metrics.average_reward + 0.05
    gap, se = _paired(fig3_runs, "mpi", "ade")
    assert gap > 4 * se and gap > 0
    gap, se = _paired(fig3_runs, "ade", "pp")
    assert gap > -4 * se
    # and ADE really ran in both modes on these episodes (else it would just be PP or MPI)
    frac = [s["periodic_fraction"] for s in fig3_runs["ade"]]
    assert all(0.0 < f < 1.0 for f in frac)


def test_episode_records_are_consistent():
    src, bob = bob_for(Config(SETTING, policy="mpi", n_steps=120))
    ep = simulate(src, bob, 120, np.random.default_rng(3), beta=1.0, D=5)
    assert ep.pulls[0]
    # pulls follow σ exactly: own stepper (pull at 0, then σ(s) after each received s)
    own = np.zeros(120, dtype=bool)
    nxt = 0
    for t, s in enumerate(ep.states):
        if t == nxt:
            own[t] = True
            nxt = t + int(bob.sigma[s])
    np.testing.assert_array_equal(ep.pulls, own)
    # Bob's estimate: the state received at a pull, else the MAP of row s of P^Δ from own
    # matrix powers (lowest index on ties), Δ the steps since the last pull
    P = np.asarray(src.P)
    est = np.empty(120, dtype=np.int64)
    for t in range(120):
        last = max(u for u in range(t + 1) if own[u])
        row = np.linalg.matrix_power(P, t - last)[ep.states[last]]
        est[t] = int(np.flatnonzero(row >= row.max() - 1e-15)[0])
    np.testing.assert_array_equal(ep.estimates, est)
    # the realised reward is 1 - β at pulls and δ(s, ŝ) elsewhere
    expect = np.where(own, 0.0, (est == ep.states).astype(float))
    np.testing.assert_array_equal(ep.rewards, expect)
    assert np.all(ep.eve_guess[-5:] == -1) and np.all(ep.eve_guess[:-5] >= 0)


def test_same_seed_same_result_and_different_seed_differs():
    a = _simulate("ade", 80, np.random.default_rng(5))
    b = _simulate("ade", 80, np.random.default_rng(5))
    c = _simulate("ade", 80, np.random.default_rng(6))
    assert a == b and (a == b) is True  # results compare field-wise, as a bool
    np.testing.assert_array_equal(a.leakage, b.leakage)
    assert not np.array_equal(a.states, c.states)
    assert a != c


def test_episode_result_is_read_only():
    ep = _simulate("mpi", 20, np.random.default_rng(1))
    assert isinstance(ep, EpisodeResult)
    for name in ("states", "pulls", "rewards", "leakage", "eve_guess", "mode"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(ep, name)[0] = 0


def test_replayed_states_give_the_sampled_episode():
    """simulate(states=x) replays a given path: it equals the episode that sampled x."""
    for kind in ("mpi", "ade"):
        sampled = _simulate(kind, 60, np.random.default_rng(8))
        src, bob = bob_for(Config(SETTING, policy=kind, n_steps=60))  # type: ignore[arg-type]
        kw = {} if kind == "ade" else {"D": SETTING.D}
        replay = simulate(src, bob, 60, None, beta=SETTING.beta, states=sampled.states, **kw)
        assert replay == sampled


def test_ade_owns_D_and_smoother():
    src, ade = bob_for(Config(SETTING, policy="ade", n_steps=10))
    assert isinstance(ade, ADE) and ade.D == SETTING.D
    for kw in ({"D": 3}, {"D": ade.D}, {"smoother": "exact"}, {"smoother": "paper"}):
        with pytest.raises(InvalidArgument, match="ADE") as exc:
            simulate(src, ade, 10, np.random.default_rng(0), beta=1.0, **kw)  # type: ignore[arg-type]
        assert exc.value.argument == next(iter(kw))
    # for a fixed timing policy D is required, and named
    pol = TimingPolicy.periodic(2, src.n_states, SETTING.t_max)
    with pytest.raises(InvalidArgument) as exc:
        simulate(src, pol, 10, np.random.default_rng(0), beta=1.0)
    assert exc.value.argument == "D"


CONFIGS = [
    Config(Setting(beta=b), policy=k, n_steps=60) for b in (0.6, 1.4) for k in ("pp", "mpi", "ade")
]


def test_sweep_is_identical_for_one_and_two_workers():
    one = run_episodes(CONFIGS, 2, seed=4, jobs=1)
    two = run_episodes(CONFIGS, 2, seed=4, jobs=2)
    assert one == two


@pytest.mark.slow
def test_sweep_is_identical_on_dask_local_cluster():
    distributed = pytest.importorskip("distributed")
    one = run_episodes(CONFIGS, 2, seed=4, jobs=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = run_episodes(CONFIGS, 2, seed=4, backend="dask", scheduler=cluster.scheduler_address)
    assert one == dask


@pytest.mark.slow
def test_dask_without_a_scheduler_starts_a_local_cluster():
    pytest.importorskip("distributed")
    assert run_episodes(CONFIGS, 2, seed=4, backend="dask") == run_episodes(CONFIGS, 2, seed=4)


def test_bad_sweep_arguments_name_the_argument():
    with pytest.raises(ValueError, match="backend"):
        run_episodes(CONFIGS[:1], 1, 0, backend="slurm")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="scheduler"):
        run_episodes(CONFIGS[:1], 1, 0, scheduler="tcp://127.0.0.1:1")  # local backend
    with pytest.raises(ValueError, match="n_episodes"):
        run_episodes(CONFIGS[:1], 0, 0)
    src, bob = bob_for(CONFIGS[2])
    with pytest.raises(InvalidArgument, match="D") as exc:
        simulate(src, bob, 10, np.random.default_rng(0), beta=1.0, D=3)
    assert exc.value.argument == "D"
    with pytest.raises(InvalidArgument) as exc:
        run_episodes(CONFIGS[:1], 0, 0)
    assert exc.value.argument == "n_episodes"


# --------------------------------------------------------------------------- Fig. 2, exact


def _own_powers(P: np.ndarray, T: int) -> np.ndarray:
    out = [np.eye(P.shape[0])]
    for _ in range(T):
        out.append(out[-1] @ P)
    return np.array(out)


def _own_stationary(A: np.ndarray) -> np.ndarray:
    """The unique stationary law of A (left eigenvector of the one eigenvalue 1)."""
    w, v = np.linalg.eig(A.T)
    ones = np.flatnonzero(np.abs(w - 1.0) < 1e-9)
    assert ones.size == 1, "stationary law not unique"
    pi = np.real(v[:, ones[0]])
    return pi / pi.sum()


def _own_optimum(P, beta, gamma, T, iters=6000):
    """Bob's optimal V*(s, Δ) by plain value iteration on the (s, Δ) MDP and its greedy
    timing policy (ties towards waiting); asserts that no visited decision is a near tie,
    so σ is determined."""
    n = P.shape[0]
    pw = _own_powers(P, T)
    m = pw[1:].max(axis=2).T  # m[s, Δ-1]
    V = np.zeros((n, T))
    for _ in range(iters):
        pull = 1.0 - beta + gamma * np.einsum("dsj,j->sd", pw[1:], V[:, 0])
        wait = np.full((n, T), -np.inf)
        wait[:, :-1] = m[:, :-1] + gamma * V[:, 1:]
        V = np.maximum(pull, wait)
    sigma = np.empty(n, dtype=np.int64)
    for s in range(n):
        for d in range(T):
            assert abs(pull[s, d] - wait[s, d]) > 1e-7 or d == T - 1
            if pull[s, d] > wait[s, d]:
                sigma[s] = d + 1
                break
    return V, sigma, m


def _own_figure2_point(src, beta: float, gamma: float, T: int) -> dict[str, float]:
    """Fig. 2 quantities from the definitions, by a per-step chain over (s, a): s the last
    received state, a = 0..σ(s)-1 the steps since it was received (a = 0 at the pull)."""
    P, mu0 = np.asarray(src.P), np.asarray(src.mu0)
    n = P.shape[0]
    V, sigma, m = _own_optimum(P, beta, gamma, T)
    pw = _own_powers(P, T)
    idx = {}
    for s in range(n):
        for a in range(sigma[s]):
            idx[s, a] = len(idx)
    A = np.zeros((len(idx), len(idx)))
    for (s, a), i in idx.items():
        if a + 1 < sigma[s]:
            A[i, idx[s, a + 1]] = 1.0
        else:
            for s2 in range(n):
                A[i, idx[s2, 0]] += pw[sigma[s], s, s2]
    pi = _own_stationary(A)
    at_pull = np.array([pi[idx[s, 0]] for s in range(n)])
    rate = float(at_pull.sum())
    tau = np.array([at_pull[sigma == k].sum() for k in range(1, T + 1)]) / rate
    h_tau = -sum(p * math.log2(p) for p in tau if p > 0)
    reward = rate * (1.0 - beta) + sum(
        pi[i] * m[s, a - 1] for (s, a), i in idx.items() if a > 0
    )
    mu = _own_stationary(P)
    mbar = mu @ m  # PP from the stationary law: every epoch starts from μ (μ0 = μ here)
    pp_avg = [(1.0 - beta + mbar[: k - 1].sum()) / k for k in range(1, T + 1)]
    pp_disc = [
        1.0 - beta + gamma * (gamma ** np.arange(k - 1) @ mbar[: k - 1]
                              + gamma ** (k - 1) * (1.0 - beta)) / (1.0 - gamma**k)
        for k in range(1, T + 1)
    ]
    best = next(k for k in range(T) if pp_avg[k] >= max(pp_avg) - 1e-9)  # ties: shorter
    return {
        "entropy_tau": h_tau,
        "transmission_rate": rate,
        "mpi_average_reward": float(reward),
        "mpi_discounted": float(1.0 - beta + gamma * mu0 @ V[:, 0]),
        "pp_average_reward": pp_avg[best],
        "pp_period": best + 1,
        "pp_discounted": pp_disc[best],
    }


def test_figure2_equals_the_definitions():
    thetas, betas = (1.0, 32.0), (0.2, 1.0, 2.0)
    rows = figure2_table(thetas=thetas, betas=betas)
    assert [(r["theta"], r["beta"]) for r in rows] == [(t, b) for t in thetas for b in betas]
    base = Setting()
    for r in rows:
        assert r["theta_reading"] == "inverse"  # the default reading
        src = setting_baselines(Setting(theta=r["theta"], beta=r["beta"])).problem.source
        np.testing.assert_allclose(src.mu0, _own_stationary(np.asarray(src.P)), atol=1e-10)
        want = _own_figure2_point(src, r["beta"], base.gamma, base.t_max)
        for key in ("entropy_tau", "transmission_rate", "mpi_average_reward",
                    "pp_average_reward", "mpi_discounted", "pp_discounted"):
            assert r[key] == pytest.approx(want[key], abs=1e-8), (r["theta"], r["beta"], key)
        assert r["pp_period"] == want["pp_period"]
        assert 0.0 <= r["entropy_tau"] <= np.log2(10) + 1e-12
        assert 0.1 - 1e-12 <= r["transmission_rate"] <= 1.0 + 1e-12
        assert r["mpi_discounted"] >= r["pp_discounted"] - 1e-9
    # not vacuous: the grid has both a non-periodic MPI schedule (H(τ) > 0) and rates < 1
    assert max(r["entropy_tau"] for r in rows) > 0.5
    assert min(r["transmission_rate"] for r in rows) < 0.5


def test_grid_table_has_every_point_and_metric():
    rows = grid_table(1, 30, 0, thetas=(2.0, 64.0), betas=(0.4, 1.8), policies=("pp", "mpi"))
    assert len(rows) == 2 * 2 * 2
    assert {r["policy"] for r in rows} == {"pp", "mpi"}
    for r in rows:
        for k in ("mean_leakage", "mean_reward", "bob_accuracy", "eve_accuracy"):
            assert np.isfinite(r[k])


def test_batched_readout_equals_the_step_by_step_loop():
    """A fixed policy's trace is read out in chunks (readouts / window_readouts); it must
    give the very floats and guesses of the one per-step loop (leakage_steps), whatever the
    chunk size, on random chains, policies and delays."""
    import goeformal.eavesdropping.leakage as lk
    from goeformal.chains import MarkovSource, random_ergodic, sample_path
    from goeformal.eavesdropping import EveModel, EveTracker, leakage_steps, readouts
    from goeformal.scheduling import TimingPolicy, pull_pattern

    for seed in range(40):
        rng = np.random.default_rng([3, seed])
        S, T = int(rng.integers(2, 6)), int(rng.integers(1, 5))
        src = MarkovSource(random_ergodic(S, rng, density=float(rng.uniform(0.4, 1.0))),
                           rng.dirichlet(np.ones(S)))
        pol = TimingPolicy(rng.integers(1, T + 1, size=S), T)
        D, N = int(rng.integers(0, 7)), int(rng.integers(1, 120))
        y = pull_pattern(sample_path(src, N, rng), pol)
        want = list(leakage_steps(EveTracker(EveModel(src, pol), D), y))
        chunk = lk.READOUT_CHUNK
        try:
            lk.READOUT_CHUNK = int(rng.integers(1, 40))
            leak, guess = readouts(EveTracker(EveModel(src, pol), D), y)
        finally:
            lk.READOUT_CHUNK = chunk
        assert leak.tolist() == [v for v, _ in want]
        assert guess.tolist() == [g for _, g in want]


def test_forensics_default_reading_is_the_reproduction_and_scores_are_distances():
    """On a tiny grid: the default reading's Fig. 7 numbers are fig7_table's (the same
    seeds and configuration indices), the expected reward is recomputed here from the
    episode, and a reading equal to the paper's numbers scores 0."""
    from goeformal.studies import forensics as fx

    res = fx.forensics(axes={"theta_reading": ("inverse",), "gamma": (0.99,),
                             "smoother": ("exact",), "prediction": ("interval", "pull"),
                             "eve": ("naive",)},
                       grid=(1, 20), fig7=(2, 30), thetas=(32.0,), betas=(1.0, 2.0))
    assert len(res.rows) == 2 * 2 * 2  # prediction x accuracy steps x reward
    default = next(r for r in res.rows if r["label"] == "default")
    table = fig7_table(2, 30, 0)
    for d in (1, 5, 10, 15):
        row = {r["policy"]: r for r in table if r["D"] == d}
        got = default["numbers"]["fig7"][d]
        assert got["leak_mpi"] == pytest.approx(row["mpi"]["mean_leakage"], abs=1e-12)
        assert got["leak_ade"] == pytest.approx(row["ade"]["mean_leakage"], abs=1e-12)
        assert got["reward_pp"] == pytest.approx(row["pp"]["mean_reward"], abs=1e-12)
    # expected reward of one episode, written out: 1 - β at a pull, else max_j (P^Δ)[s_last, j]
    cfg = Config(Setting(), policy="mpi", n_steps=40)
    src, _ = bob_for(cfg)
    ep = simulate_config(cfg, np.random.default_rng(0))
    P = src.matrix_powers(10)
    want, last = [], 0
    for n in range(40):
        if ep.pulls[n]:
            last = n
            want.append(0.0)  # β = 1
        else:
            want.append(P[n - last][ep.states[last]].max())
    got = fx._episode_metrics(ep, P, 0.6)["reward_expected"]
    assert got == pytest.approx(np.mean(want), abs=1e-12)
    perfect = {"fig3": dict(fx.PAPER["fig3"]), "grid": dict(fx.PAPER["grid"]),
               "fig7": {d: dict(v) for d, v in fx.PAPER["fig7"].items()}}
    assert fx.scores(perfect) == {"fig3": 0.0, "fig7": 0.0, "grid": 0.0, "overall": 0.0}
    assert set(res.claims) == set(fx.CLAIMS) and set(res.best) >= {"overall", "fig7"}


def test_forensics_switch_study_reads_bob_at_pp_pulls_and_uses_the_settings_l_max():
    """ade_switch_study (one simulate run per episode, with an observer) against a
    controller and tracker driven by hand: L_per is Bob's prediction at each pull ending a
    PP interval, read before he decides there; the switches are the mode changes of his
    decisions; the blind updates are his tracker's. The share above L_max is the
    setting's, not 0.6; simulate refuses an observer for a fixed policy."""
    from dataclasses import replace

    from goeformal.chains import sample_path
    from goeformal.countermeasures import BobController, predict_leakage
    from goeformal.eavesdropping import track
    from goeformal.studies import forensics as fx

    st, E, N = Setting(n_states=10, D=3), 2, 80
    got = fx.ade_switch_study(st, n_episodes=E, n_steps=N, seed=3)
    for key, row in got.items():
        rule, eve = key.split("/")
        src, ade = bob_for(Config(replace(st, prediction=rule, eve=eve), policy="ade",
                                  n_steps=N))
        T = ade.period
        table = None if eve == "naive" else np.full((2, 10), T)
        lp, ups, downs, in_pp, blind = [], 0, 0, 0, 0
        for e in range(E):
            bob = BobController(src, ade)
            x = sample_path(src, N, np.random.default_rng([3, 4, e]))
            for tr in track(bob.tracker, bob.pulls(x)):
                if tr.last_pull == tr.n and bob.mode == 1:
                    lp.append(predict_leakage(tr, T, table, rule=rule))
            modes = [0] + [m for _, m, _ in bob.decisions]
            ups += int(np.sum(np.diff(modes) > 0))
            downs += int(np.sum(np.diff(modes) < 0))
            ends = [n for n, _, _ in bob.decisions[1:]] + [N]
            in_pp += sum(b - a for (a, m, _), b in zip(bob.decisions, ends, strict=True) if m)
            blind += len(bob.tracker.blind_steps)
        assert row["pp_pulls"] == len(lp) > 0
        assert row["l_per_mean"] == pytest.approx(np.mean(lp), abs=1e-12)
        assert row["l_per_below_l_min"] == pytest.approx(np.mean(np.array(lp) < 0.4))
        assert (row["switches_to_periodic"], row["switches_to_goal"]) == (ups / E, downs / E)
        assert row["periodic_share"] == pytest.approx(in_pp / (E * N), abs=1e-12)
        want = blind / max(1, round(in_pp / T)) if eve == "naive" else 0.0
        assert row["blind_updates_per_pp_interval"] == pytest.approx(want, abs=1e-12)
    assert got["pull/naive"]["switches_to_goal"] > 0 and got["interval/naive"][
        "blind_updates_per_pp_interval"] > 0
    # the share above L_max follows the setting's l_max
    cfg = Config(Setting(), policy="mpi", n_steps=60)
    src, _ = bob_for(cfg)
    ep = simulate_config(cfg, np.random.default_rng(1))
    for l_max in (0.3, 0.6, 0.9):
        got_above = fx._episode_metrics(ep, src.matrix_powers(10), l_max)["above_lmax"]
        assert got_above == np.mean(ep.leakage > l_max + 1e-12)
    assert len({float(np.mean(ep.leakage > v)) for v in (0.3, 0.6, 0.9)}) > 1
    src, pol = bob_for(cfg)
    with pytest.raises(InvalidArgument) as err:
        simulate(src, pol, 10, np.random.default_rng(0), beta=1.0, D=1,
                 observer=lambda n, bob: None)
    assert err.value.argument == "observer"
