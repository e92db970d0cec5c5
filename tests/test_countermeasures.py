"""ADE (Alg. 1) and the Eve models it is judged against."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from goeformal.chains import MarkovSource, entropy_bits, random_ergodic, sample_path
from goeformal.countermeasures import ADE, ade_rule, make_eve_tracker, predict_leakage
from goeformal.eavesdropping import (
    EveModel,
    EveTracker,
    ImpossibleObservationError,
    brute_force_leakage,
    track,
)
from goeformal.errors import InvalidArgument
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
        ({"smoother": "guess"}, "smoother"),
        ({"prediction": "tomorrow"}, "prediction"),
    ],
)
def test_ade_validates_its_parameters(kwargs, name):
    base = {"policy": TimingPolicy([1, 2, 3], 3), "period": 2}
    with pytest.raises(InvalidArgument, match=name) as exc:
        ADE(**{**base, **kwargs})
    assert exc.value.argument == name


def test_ade_parameters_are_keyword_only_and_method_is_gone():
    pol = TimingPolicy([1, 2, 3], 3)
    with pytest.raises(TypeError):
        ADE(pol, 2)  # type: ignore[misc]
    with pytest.raises(TypeError, match="method"):
        ADE(pol, period=2, method="exact")  # type: ignore[call-arg]


def _tiny(seed: int, S: int = 3, T: int = 3) -> tuple[MarkovSource, TimingPolicy]:
    rng = np.random.default_rng(seed)
    P = random_ergodic(S, rng, density=0.7)
    src = MarkovSource(P, rng.dirichlet(np.ones(S)))
    sig = rng.permutation(np.resize(np.arange(1, T + 1), S))
    return src, TimingPolicy(sig, T)


def _own_pulls(states: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Bob following σ on a state path, written out: pull at 0, then σ(s) after each s."""
    y = np.zeros(states.size, dtype=bool)
    nxt = 0
    for t, s in enumerate(states):
        if t == nxt:
            y[t] = True
            nxt = t + int(sigma[s])
    return y


@pytest.mark.parametrize("rule", ["interval", "pull"])
@pytest.mark.parametrize("seed", range(6))
def test_predict_leakage_equals_brute_force_on_the_extended_pattern(seed, rule):
    """predict_leakage(tracker, τ) is max over k = 1..τ of L_E(n + k; D) on the pattern
    extended by τ - 1 silent steps and a pull (rule "interval"), or L_E(n + τ; D) at that
    pull (rule "pull"); the oracle enumerates every state path (brute_force_leakage), for
    every prefix of a possible pattern and every τ that the model allows after it."""
    src, pol = _tiny(seed)
    model = EveModel(src, pol)
    D = seed % 3 + 1
    rng = np.random.default_rng([5, seed])
    x = sample_path(src, 6, rng)  # a possible path, hence a possible pattern
    y = _own_pulls(x, pol.sigma)
    checked = 0
    for n in range(y.size):
        tr = EveTracker(model, D, on_impossible="blind")
        for v in y[1 : n + 1]:
            tr.observe(bool(v))
        for tau in range(1, pol.t_max + 1):
            ext = np.concatenate([y[: n + 1], np.zeros(tau, dtype=bool)])
            ext[-1] = True
            ks = range(1, tau + 1) if rule == "interval" else [tau]
            try:
                want = max(brute_force_leakage(model, ext[: n + 1 + k], D) for k in ks)
            except ImpossibleObservationError:
                continue  # Eve rules this interval out: predicted blindly, not compared
            assert predict_leakage(tr, tau, None, rule=rule) == pytest.approx(want, abs=1e-10)
            checked += 1
        assert tr.n == n  # the prediction works on a copy
    assert checked >= y.size  # at least one admissible τ after every prefix


@pytest.mark.parametrize("prediction", ["interval", "pull"])
@pytest.mark.parametrize("seed", range(6))
def test_aware_eve_is_exact_against_enumeration(seed, prediction):
    """The aware Eve's beliefs equal the brute-force posterior of ADE's own behaviour:
    enumerate every state path, replay ADE on it, group paths by the pull pattern."""
    src, pol = _tiny(seed)
    n, D = 5, 5
    # Thresholds computed from the chain, not fitted: Bob's predictions (as ADE makes them
    # for an aware Eve) on the public history, which is the same on every path up to the
    # first pull after step 0. L_max = the smallest goal-oriented prediction at step 0, so
    # Bob leaves mode 0 at step 0 whatever s(0); L_min halfway between L_max and the PP
    # prediction at step 2 (the first PP pull, history 1 0 1), so he comes back then.
    S = src.n_states
    sem, per = np.tile(pol.sigma, (2, 1)), np.full((2, S), 2)
    kw = {"period": 2, "D": D, "eve": "aware", "prediction": prediction}
    probe = make_eve_tracker(src, ADE(pol, **kw))
    hi = min(predict_leakage(probe, int(v), sem, rule=prediction) for v in np.unique(pol.sigma))
    probe = make_eve_tracker(src, ADE(pol, l_min=0.0, l_max=hi, **kw))
    probe.observe(False)
    probe.observe(True)
    l_per_2 = predict_leakage(probe, 2, per, rule=prediction)
    if not 0.0 <= l_per_2 < hi <= 1.0:
        pytest.skip(f"thresholds from this chain do not make ADE switch ({l_per_2}, {hi})")
    lo = 0.5 * (l_per_2 + hi)
    ade = ADE(pol, l_min=lo, l_max=hi, **kw)
    weights, patterns, leaks = [], [], []
    modes_seen, first_modes = set(), set()
    for path in itertools.product(range(S), repeat=n + 1):
        x = np.array(path)
        p = src.mu0[x[0]] * np.prod(src.P[x[:-1], x[1:]])
        if p == 0:
            continue
        ep = simulate(src, ade, n + 1, None, beta=0.5, states=x)
        modes_seen.update(ep.mode.tolist())
        first_modes.add((int(ep.mode[0]), int(ep.mode[2])))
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
    # ADE really switches on this chain, both ways, as the thresholds were computed to make
    # it: PP from step 0 and back to σ at step 2 on every path
    assert modes_seen == {0, 1}
    assert first_modes == {(1, 0)}


def test_make_eve_tracker_rejects_unknown_bob():
    src, _ = _tiny(0)
    with pytest.raises(ValueError, match="bob"):
        make_eve_tracker(src, "mpi", 3)  # type: ignore[arg-type]


def test_ade_owns_D_and_smoother_in_every_entry_point():
    from goeformal.countermeasures import BobController

    src, pol = _tiny(3)
    ade = ADE(pol, period=2, D=4, smoother="paper")
    refused = [((3,), {}, "D"), ((4,), {}, "D"), ((), {"smoother": "exact"}, "smoother")]
    for make in (make_eve_tracker, BobController):
        for args, kw, name in refused:
            with pytest.raises(InvalidArgument, match="ADE") as exc:
                make(src, ade, *args, **kw)
            assert exc.value.argument == name
    for tr in (make_eve_tracker(src, ade), BobController(src, ade).tracker):
        assert tr.D == 4 and tr.smoother == "paper"
    with pytest.raises(InvalidArgument) as exc:
        make_eve_tracker(src, pol)  # a fixed policy needs Eve's D
    assert exc.value.argument == "D"


@pytest.mark.parametrize("eve", ["naive", "aware"])
def test_ade_chooser_replays_the_simulator(eve):
    src, pol = _tiny(2)
    ade = ADE(pol, period=2, l_min=0.4, l_max=0.6, D=3, eve=eve)
    from goeformal.countermeasures import ade_chooser

    choose = ade_chooser(src, ade)
    ep = simulate(src, ade, 30, np.random.default_rng(9), beta=0.5)
    t = np.flatnonzero(ep.pulls)
    for k in range(len(t) - 1):
        assert choose(list(t[: k + 1]), list(ep.states[t[: k + 1]])) == t[k + 1] - t[k]



def test_ade_replay_and_controller_refuse_states_outside_the_chain():
    # a negative state would silently index the last row of the tables (numpy wrap-around)
    from goeformal.countermeasures import BobController, ade_chooser

    src = MarkovSource([[0.9, 0.1], [0.5, 0.5]])
    ade = ADE(TimingPolicy([4, 1], 4), period=2, l_min=0.4, l_max=0.6, D=1, eve="aware")
    chooser = ade_chooser(src, ade)
    for bad in ([-1], [2]):
        with pytest.raises(InvalidArgument) as info:
            chooser([0], bad)
        assert info.value.argument == "states"
    with pytest.raises(InvalidArgument) as info:
        chooser([0, 0], [0, 1])
    assert info.value.argument == "pull_times"
    bob = BobController(src, TimingPolicy([4, 1], 4), 1)
    with pytest.raises(InvalidArgument) as info:
        bob.pulls([0, -1, 0])
    assert info.value.argument == "states"
    assert chooser([0], [0]) in (2, 4)  # a valid history still gets one of ADE's intervals


def _brute_prediction(model, y, tau, D, rule):
    """Bob's prediction written out from the oracle: the extended pattern's leakages by
    enumeration of every state path (no tracker), worst step or the pull."""
    ext = np.concatenate([y, np.zeros(tau, dtype=bool)])
    ext[-1] = True
    ks = range(1, tau + 1) if rule == "interval" else [tau]
    return max(brute_force_leakage(model, ext[: y.size + k], D) for k in ks)


@pytest.mark.parametrize("rule", ["interval", "pull"])
@pytest.mark.parametrize("seed", range(4))
def test_ade_decisions_follow_algorithm_1_on_enumerated_predictions(seed, rule):
    """ADE (naive Eve, either rule) against enumeration: at every pull whose public
    history σ can produce, Bob's mode is Alg. 1 applied to predictions computed by brute
    force over every state path. Thresholds from the first prediction of the chain (so the
    switch happens), not fitted."""
    src, pol = _tiny(seed)
    model = EveModel(src, pol)
    D = 2
    y0 = np.ones(1, dtype=bool)
    first = [_brute_prediction(model, y0, int(v), D, rule) for v in np.unique(pol.sigma)]
    l_max = float(np.clip(np.median(first), 0.0, 1.0))
    ade = ADE(pol, period=2, l_min=0.5 * l_max, l_max=l_max, D=D, prediction=rule)
    from goeformal.countermeasures import BobController

    x = sample_path(src, 9, np.random.default_rng([7, seed]))
    bob = BobController(src, ade)
    y = []
    for tracker in track(bob.tracker, bob.pulls(x)):
        y.append(tracker.last_pull == tracker.n)
    checked = 0
    mode = 0
    for n, new_mode, _ in bob.decisions:
        hist = np.array(y[: n + 1], dtype=bool)
        # Alg. 1 reads L_sem in mode 0 and L_per in mode 1
        tau, threshold = (int(pol.sigma[x[n]]), ade.l_max) if mode == 0 else (2, ade.l_min)
        try:
            pred = _brute_prediction(model, hist, tau, D, rule)
        except ImpossibleObservationError:
            mode = new_mode  # σ cannot produce this: the naive Eve predicts blindly
            continue
        want = ade_rule(mode, pred, pred, ade.l_min, ade.l_max)
        if abs(pred - threshold) > 1e-9:  # no round-off tie at the threshold
            assert new_mode == want, (n, mode, pred)
            checked += 1
        mode = new_mode
    assert checked >= 2


@pytest.mark.parametrize("rule", ["interval", "pull"])
def test_batched_predictions_equal_the_step_by_step_walk(rule, monkeypatch):
    """ADE's one-mode predictions are read out in one batch; forcing the step-by-step walk
    (the tracker declared not batchable) must give the very same floats and forecasts, on
    histories where the naive Eve goes blind (intervals σ cannot produce) and where not."""
    from goeformal.countermeasures import _predictions

    checked = blind = 0
    for seed in range(12):
        src, pol = _tiny(seed, S=4, T=4)
        rng = np.random.default_rng([11, seed])
        tr = EveTracker(EveModel(src, pol), int(rng.integers(0, 5)), on_impossible="blind")
        for _ in range(12):  # a random public history, possible or not under σ
            tr.observe(bool(rng.random() < 0.4) or tr.n + 1 - tr.last_pull >= pol.t_max)
            if tr.last_pull != tr.n:
                continue
            taus = sorted({int(v) for v in rng.integers(1, pol.t_max + 1, size=3)})
            fast_f, slow_f = {}, {}
            fast = _predictions(tr, taus, None, rule, fast_f)
            with monkeypatch.context() as m:
                m.setattr(EveTracker, "_batchable", lambda self: False)
                slow = _predictions(tr, taus, None, rule, slow_f)
            assert fast == slow and fast_f == slow_f
            checked += 1
        blind += bool(tr.blind_steps)
    assert checked >= 30 and blind >= 3


@pytest.mark.parametrize("rule", ["interval", "pull"])
def test_walk_ahead_changes_no_number(rule, monkeypatch):
    """ADE's predictions walked several intervals ahead (one batch, in either mode) give
    the very episodes of one prediction per pull: same leakage, guesses and modes, on tiny
    chains and thresholds where the naive ADE switches both ways and stays in each mode."""
    switched_back = stayed = 0
    for seed in range(8):
        src, pol = _tiny(seed, S=4, T=4)
        ade = ADE(pol, period=3, l_min=0.55, l_max=0.75, D=2, prediction=rule)
        rng_seed = [21, seed]
        fast = simulate(src, ade, 150, np.random.default_rng(rng_seed), beta=0.5)
        with monkeypatch.context() as m:
            m.setattr(ADE, "_walk_ahead", lambda self, *args: {})
            slow = simulate(src, ade, 150, np.random.default_rng(rng_seed), beta=0.5)
        for name in ("leakage", "eve_guess", "mode", "pulls"):
            assert getattr(fast, name).tolist() == getattr(slow, name).tolist(), name
        switched_back += fast.switches()["switches_to_goal"] > 0
        runs = "".join(map(str, fast.mode.tolist())).split("0")
        stayed += max(map(len, runs)) >= 9  # three periodic intervals in a row
    assert switched_back >= 2 and stayed >= 2
