"""Long episodes: streaming with bounded memory, no underflow, chunk consistency."""

from __future__ import annotations

import tracemalloc
from collections.abc import Iterator

import numpy as np
import pytest

from goeformal.chains import MarkovSource, paper_chain
from goeformal.eavesdropping import EveModel, EveTracker, iter_leakage, leakage_trace
from goeformal.scheduling import SchedulingProblem, TimingPolicy, solve_mpi


@pytest.fixture(scope="module")
def paper_model() -> EveModel:
    src = paper_chain(30, 32, theta_reading="inverse")
    return EveModel(src, solve_mpi(SchedulingProblem(src, beta=1.0)).policy)


def stream_pulls(src: MarkovSource, pol: TimingPolicy, n: int, seed: int) -> Iterator[bool]:
    """Pulls of an episode generated step by step (the path is never stored)."""
    rng = np.random.default_rng(seed)
    cum = np.cumsum(src.P, axis=1)
    x = int(rng.choice(src.n_states, p=src.mu0))
    nxt = 0
    for t in range(n):
        if t > 0:
            x = int(np.searchsorted(cum[x], rng.random(), side="right"))
        pull = t == nxt
        if pull:
            nxt = t + int(pol.sigma[x])
        yield pull


def test_stream_equals_batch(paper_model):
    pulls = list(stream_pulls(paper_model.source, paper_model.policy, 3000, 1))
    batch = leakage_trace(paper_model, pulls, 5)
    streamed = list(iter_leakage(paper_model, iter(pulls), 5))
    np.testing.assert_array_equal(batch.leakage, [v for v, _ in streamed])
    np.testing.assert_array_equal(batch.guess[: 3000 - 5], [g for _, g in streamed][5:])


def _peak(model: EveModel, n: int) -> int:
    tracemalloc.start()
    for _ in iter_leakage(model, stream_pulls(model.source, model.policy, n, 2), 5):
        pass
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def test_memory_does_not_grow_with_the_number_of_steps(paper_model):
    small, large = _peak(paper_model, 1_000), _peak(paper_model, 10_000)
    # 10x the steps: a per-step cost of even 8 bytes would add 72 kB
    assert large < small + 64_000


def test_chunked_recomputation_equals_one_pass(paper_model):
    """For m >= t_k the past enters only through the epoch filter f_k, so a fresh Eve
    started at pull t_k with prior f_k gives the same L_E(n; D) for n >= t_k + D."""
    D, n_steps = 5, 20_000
    pulls = np.fromiter(stream_pulls(paper_model.source, paper_model.policy, n_steps, 3),
                        dtype=bool)
    whole = leakage_trace(paper_model, pulls, D).leakage
    assert np.all(np.isfinite(whole))
    tk = int(np.flatnonzero(pulls[: n_steps // 2])[-1])
    tr = EveTracker(paper_model, D)
    for y in pulls[1 : tk + 1]:
        tr.observe(bool(y))
    fk = tr.epoch_filter
    chunk_model = EveModel(MarkovSource(paper_model.source.P, fk), paper_model.policy)
    chunk = leakage_trace(chunk_model, pulls[tk:], D).leakage
    np.testing.assert_allclose(chunk[D:], whole[tk + D :], rtol=0, atol=1e-9)
