"""Cross-check of Eve's exact smoother against pomegranate's HMM (an independent
forward-backward implementation in torch).

The per-step HMM of ``goeformal.eavesdropping.per_step_hmm`` is exported to
``pomegranate.hmm.DenseHMM`` by ``PerStepHMM.to_pomegranate`` (one ``Categorical``
emission per hidden state); the
state marginals of ``predict_proba`` must equal ``smooth(...).posteriors`` at 1e-8, and
pomegranate's log-probability (with all end probabilities 1, i.e. no end constraint)
must equal ``smooth(...).loglik``. Patterns are sampled from the model, so they are
possible. Torch's default dtype is switched to float64 for the test and restored after
(in float32 the agreement is only ~1e-7).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from goeformal.chains import MarkovSource, paper_chain, random_ergodic, sample_path
from goeformal.eavesdropping import EveModel, PerStepHMM, per_step_hmm, smooth
from goeformal.scheduling import SchedulingProblem, TimingPolicy, pull_pattern, solve_mpi

torch = pytest.importorskip("torch")
pytest.importorskip("pomegranate.hmm")
pytest.importorskip("pomegranate.distributions")

ATOL = 1e-8


@pytest.fixture(autouse=True)
def float64_torch():
    old = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    try:
        yield
    finally:
        torch.set_default_dtype(old)


def pomegranate_marginals(hmm: PerStepHMM, pulls: np.ndarray) -> tuple[np.ndarray, float]:
    model = hmm.to_pomegranate()
    X = torch.tensor(np.asarray(pulls, dtype=np.int64)[None, :, None])
    post = model.predict_proba(X)[0].numpy()  # (n, |S| t_max)
    logp = float(model.log_probability(X)[0])
    return post @ hmm.marginal_matrix(), logp


def _case(rng: np.random.Generator, kind: str) -> tuple[EveModel, np.ndarray]:
    S = int(rng.integers(2, 6))
    T = int(rng.integers(1, 5))
    n = int(rng.integers(1, 12))
    if kind == "deterministic":
        P = np.eye(S)[rng.integers(0, S, size=S)]
    else:
        P = random_ergodic(S, rng, density=0.6 if kind == "dense" else 0.1)
    src = MarkovSource(P, rng.dirichlet(np.ones(S)))
    pol = TimingPolicy(rng.integers(1, T + 1, size=S), T)
    return EveModel(src, pol), pull_pattern(sample_path(src, n + 1, rng), pol)


@pytest.mark.parametrize("kind", ["dense", "sparse", "deterministic"])
def test_pomegranate_marginals_equal_exact_smoother(kind):
    rng = np.random.default_rng({"dense": 101, "sparse": 102, "deterministic": 103}[kind])
    for _ in range(25):
        model, y = _case(rng, kind)
        sm = smooth(model, y)
        marg, logp = pomegranate_marginals(per_step_hmm(model), y)
        assert np.all(np.isfinite(marg))
        np.testing.assert_allclose(marg, sm.posteriors, atol=ATOL, rtol=0)
        assert logp == pytest.approx(sm.loglik, abs=1e-8)


def test_pomegranate_hand_case():
    """P = [[.9,.1],[.2,.8]], σ = (1, 2), pulls 1101 (see test_eavesdropping)."""
    P = np.array([[0.9, 0.1], [0.2, 0.8]])
    m = EveModel(MarkovSource(P, [0.5, 0.5]), TimingPolicy([1, 2], 2))
    marg, logp = pomegranate_marginals(per_step_hmm(m), np.array([1, 1, 0, 1]))
    np.testing.assert_allclose(marg, [[1, 0], [0, 1], [0.2, 0.8], [0.34, 0.66]], atol=ATOL, rtol=0)
    assert logp == pytest.approx(math.log(0.05), abs=1e-10)


def test_pomegranate_on_paper_chain_episode():
    """The paper chain (θ = 32, inverse reading), β = 1 MPI policy: one 40-step episode
    (300 hidden states; kept short because pomegranate's dense E-step is O(n |Z|^2))."""
    src = paper_chain(30, 32, theta_reading="inverse")
    pol = solve_mpi(SchedulingProblem(src, beta=1.0)).policy
    model = EveModel(src, pol)
    y = pull_pattern(sample_path(src, 40, np.random.default_rng(104)), pol)
    sm = smooth(model, y)
    marg, logp = pomegranate_marginals(per_step_hmm(model), y)
    np.testing.assert_allclose(marg, sm.posteriors, atol=ATOL, rtol=0)
    assert logp == pytest.approx(sm.loglik, rel=1e-10)
