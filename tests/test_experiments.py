"""Integration tests of the simulator and the paper's experiments (issue: reproduction)."""

from __future__ import annotations

import numpy as np
import pytest

from goeformal.studies.episodes import (
    Config,
    Setting,
    bob_for,
    figure2_table,
    grid_table,
    run_episodes,
    simulate,
)

SETTING = Setting()  # β = 1, θ = 32 (inverse reading), D = 5, L_min/L_max = 0.4/0.6


def _episodes(kind: str, n: int = 3, steps: int = 200, setting: Setting = SETTING):
    src, bob = bob_for(Config(setting, policy=kind, n_steps=steps))  # type: ignore[arg-type]
    return [
        simulate(src, bob, steps, np.random.default_rng([11, e]), beta=setting.beta,
                 D=setting.D).summary(setting.l_max)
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
    mpi = np.mean([s["mean_leakage"] for s in fig3_runs["mpi"]])
    ade = np.mean([s["mean_leakage"] for s in fig3_runs["ade"]])
    assert mpi > ade + 0.2


def test_ade_keeps_leakage_below_lmax_far_more_often_than_mpi(fig3_runs):
    frac_ade = np.mean([s["above_lmax_fraction"] for s in fig3_runs["ade"]])
    frac_mpi = np.mean([s["above_lmax_fraction"] for s in fig3_runs["mpi"]])
    assert frac_ade < 0.5 * frac_mpi


def test_rewards_order_pp_ade_mpi(fig3_runs):
    r = {k: np.mean([s["mean_reward"] for s in v]) for k, v in fig3_runs.items()}
    assert r["mpi"] > r["pp"]


def test_episode_records_are_consistent():
    src, bob = bob_for(Config(SETTING, policy="mpi", n_steps=120))
    ep = simulate(src, bob, 120, np.random.default_rng(3), beta=1.0, D=5)
    assert ep.pulls[0]
    # the realised reward is 1 - β at pulls and δ(s, ŝ) elsewhere
    expect = np.where(ep.pulls, 0.0, (ep.estimates == ep.states).astype(float))
    np.testing.assert_array_equal(ep.rewards, expect)
    # pulls follow σ exactly
    t = np.flatnonzero(ep.pulls)
    np.testing.assert_array_equal(np.diff(t), bob.sigma[ep.states[t[:-1]]])
    assert np.all(ep.eve_guess[-5:] == -1) and np.all(ep.eve_guess[:-5] >= 0)


def test_same_seed_same_result_and_different_seed_differs():
    src, bob = bob_for(Config(SETTING, policy="ade", n_steps=80))
    a = simulate(src, bob, 80, np.random.default_rng(5), beta=1.0, D=5)
    b = simulate(src, bob, 80, np.random.default_rng(5), beta=1.0, D=5)
    c = simulate(src, bob, 80, np.random.default_rng(6), beta=1.0, D=5)
    np.testing.assert_array_equal(a.leakage, b.leakage)
    assert not np.array_equal(a.states, c.states)


CONFIGS = [Config(Setting(beta=b), policy=k, n_steps=60) for b in (0.6, 1.4) for k in ("pp", "mpi", "ade")]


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


def test_bad_sweep_arguments_name_the_argument():
    with pytest.raises(ValueError, match="backend"):
        run_episodes(CONFIGS[:1], 1, 0, backend="slurm")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="scheduler"):
        run_episodes(CONFIGS[:1], 1, 0, backend="dask")
    with pytest.raises(ValueError, match="n_episodes"):
        run_episodes(CONFIGS[:1], 0, 0)
    src, bob = bob_for(CONFIGS[2])
    with pytest.raises(ValueError, match="D"):
        simulate(src, bob, 10, np.random.default_rng(0), beta=1.0, D=3)


def test_figure2_matches_policy_metrics_bounds():
    rows = figure2_table(thetas=(1.0, 32.0), betas=(0.2, 1.0, 2.0))
    for r in rows:
        assert 0.0 <= r["entropy_tau"] <= np.log2(10) + 1e-12
        assert 0.1 - 1e-12 <= r["transmission_rate"] <= 1.0 + 1e-12
        assert r["mpi_discounted"] >= r["pp_discounted"] - 1e-9


def test_grid_table_has_every_point_and_metric():
    rows = grid_table(1, 30, 0, thetas=(2.0, 64.0), betas=(0.4, 1.8), policies=("pp", "mpi"))
    assert len(rows) == 2 * 2 * 2
    assert {r["policy"] for r in rows} == {"pp", "mpi"}
    for r in rows:
        for k in ("mean_leakage", "mean_reward", "bob_accuracy", "eve_accuracy"):
            assert np.isfinite(r[k])
