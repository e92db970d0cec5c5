"""ADE (Alg. 1) and the Eve models it is judged against."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from goeformal.chains import MarkovSource, entropy_bits, random_ergodic
from goeformal.countermeasures import ADE, ade_rule, make_eve_tracker, predict_leakage
from goeformal.eavesdropping import EveModel, EveTracker
from goeformal.scheduling import TimingPolicy
from goeformal.studies.episodes import simulate


@pytest.mark.parametrize(
    ("xi", "l_sem", "l_per", "expected"),
    [
        (0, 0.60, 0.0, 1),  # L_sem >= L_max switches to PP (boundary included)
        (0, 0.59, 0.9, 0),
        (1, 0.0, 0.40, 1),  # L_per < L_min is strict
        (1, 0.9, 0.39, 0),
    ],
)
def test_ade_rule_follows_algorithm_1(xi, l_sem, l_per, expected):
    assert ade_rule(xi, l_sem, l_per, 0.4, 0.6) == expected


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"l_min": 0.7, "l_max": 0.6}, "l_min"),
        ({"l_min": -0.1}, "l_min"),
        ({"l_max": 1.5}, "l_max"),
        ({"period": 0}, "period"),
        ({"period": 4}, "period"),
        ({"D": -1}, "D"),
        ({"eve": "psychic"}, "eve"),
        ({"method": "guess"}, "method"),
    ],
)
def test_ade_validates_its_parameters(kwargs, name):
    base = {"policy": TimingPolicy([1, 2, 3], 3), "period": 2}
    with pytest.raises(ValueError, match=name):
        ADE(**{**base, **kwargs})


def _tiny(seed: int, S: int = 3, T: int = 3) -> tuple[MarkovSource, TimingPolicy]:
    rng = np.random.default_rng(seed)
    P = random_ergodic(S, rng, density=0.7)
    src = MarkovSource(P, rng.dirichlet(np.ones(S)))
    sig = rng.permutation(np.resize(np.arange(1, T + 1), S))
    return src, TimingPolicy(sig, T)


def test_predict_leakage_matches_a_manual_replay():
    src, pol = _tiny(1)
    tr = EveTracker(EveModel(src, pol), 2, on_impossible="blind")
    tau = int(pol.sigma[0])
    manual = EveTracker(EveModel(src, pol), 2, on_impossible="blind")
    best = -np.inf
    for k in range(1, tau + 1):
        manual.observe(k == tau)
        H = src.stationary_entropy
        best = max(best, max(1 - entropy_bits(b) / H for b in manual.beliefs()))
    assert predict_leakage(tr, tau, None) == pytest.approx(best, abs=1e-12)
    assert tr.n == 0  # the prediction works on a copy


@pytest.mark.parametrize("seed", range(6))
def test_aware_eve_is_exact_against_enumeration(seed):
    """The aware Eve's beliefs equal the brute-force posterior of ADE's own behaviour:
    enumerate every state path, replay ADE on it, group paths by the pull pattern."""
    src, pol = _tiny(seed)
    n, D = 5, 5
    # thresholds per seed, picked (by a scan of sampled episodes) so that ADE switches
    lo, hi = [(0.6, 0.9), (0.2, 0.5), (0.4, 0.6), (0.5, 0.8), (0.2, 0.2), (0.3, 0.4)][seed]
    ade = ADE(pol, period=2, l_min=lo, l_max=hi, D=D, eve="aware")
    S = src.n_states
    weights, patterns, leaks = [], [], []
    modes_seen = set()
    for path in itertools.product(range(S), repeat=n + 1):
        x = np.array(path)
        p = src.mu0[x[0]] * np.prod(src.P[x[:-1], x[1:]])
        if p == 0:
            continue
        ep = simulate(src, ade, n + 1, np.random.default_rng(0), beta=0.5, D=D, states=x)
        modes_seen.update(ep.mode.tolist())
        weights.append(p)
        patterns.append(ep.pulls.tobytes())
        leaks.append(ep.leakage[-1])
    weights = np.array(weights)
    paths = [np.array(p) for p in itertools.product(range(S), repeat=n + 1)
             if src.mu0[p[0]] * np.prod(src.P[np.array(p[:-1]), np.array(p[1:])]) > 0]
    H = src.stationary_entropy
    for pat in set(patterns):
        idx = [i for i, q in enumerate(patterns) if q == pat]
        w = weights[idx] / weights[idx].sum()
        post = np.zeros((n + 1, S))
        for wi, i in zip(w, idx, strict=True):
            post[np.arange(n + 1), paths[i]] += wi
        exact = max(1 - entropy_bits(post[n - d]) / H for d in range(D + 1))
        for i in idx:
            assert leaks[i] == pytest.approx(exact, abs=1e-10)
    # the thresholds of every seed are chosen so that ADE really switches on this chain
    assert modes_seen == {0, 1}


def test_make_eve_tracker_rejects_unknown_bob():
    src, _ = _tiny(0)
    with pytest.raises(ValueError, match="bob"):
        make_eve_tracker(src, "mpi", 3)  # type: ignore[arg-type]


@pytest.mark.parametrize("eve", ["naive", "aware"])
def test_ade_chooser_replays_the_simulator(eve):
    src, pol = _tiny(2)
    ade = ADE(pol, period=2, l_min=0.4, l_max=0.6, D=3, eve=eve)
    from goeformal.countermeasures import ade_chooser

    choose = ade_chooser(src, ade)
    ep = simulate(src, ade, 30, np.random.default_rng(9), beta=0.5, D=3)
    t = np.flatnonzero(ep.pulls)
    for k in range(len(t) - 1):
        assert choose(list(t[: k + 1]), list(ep.states[t[: k + 1]])) == t[k + 1] - t[k]
