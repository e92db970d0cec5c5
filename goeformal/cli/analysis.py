"""The analysis commands: ``chain``, ``schedule`` and ``leakage``."""

from __future__ import annotations

from typing import Annotated

import typer

from goeformal.cli import _common as common
from goeformal.cli._common import (
    READING,
    Beta,
    ChainPath,
    DOpt,
    Gamma,
    Json,
    PolicyOpt,
    SmootherArg,
    SmootherOpt,
    States,
    Theta,
    ThetaReadingOpt,
    Tmax,
    app,
)
from goeformal.scheduling import DEFAULT_GAMMA, SchedulingProblem

__all__ = ["chain", "leakage", "schedule"]


@app.command()
def chain(
    states: States = 30, theta: Theta = 32.0, theta_reading: ThetaReadingOpt = READING,
    chain: ChainPath = None, json_out: Json = False,
    mixing_threshold: Annotated[float, typer.Option(help="TV threshold of the mixing time.")]
    = 0.25,
) -> None:
    """Summary of a chain: stationary law and entropy, period, irreducibility, mixing time."""
    src = common.source(states, theta, theta_reading, chain)
    common.emit(src.summary(mixing_threshold), json_out)


@app.command()
def schedule(
    states: States = 30, theta: Theta = 32.0, theta_reading: ThetaReadingOpt = READING,
    beta: Beta = 1.0, gamma: Gamma = DEFAULT_GAMMA, tmax: Tmax = 10, chain: ChainPath = None,
    json_out: Json = False,
) -> None:
    """Bob's MPI schedule σ, its rate and H(τ), and the best periodic polling.

    ``expected_reward`` is the exact long-run average reward per step."""
    from goeformal.studies.reports import schedule_report

    src = common.source(states, theta, theta_reading, chain)
    prob = SchedulingProblem(src, beta=beta, gamma=gamma, t_max=tmax)
    common.emit(schedule_report(prob), json_out)


@app.command()
def leakage(
    states: States = 30, theta: Theta = 32.0, theta_reading: ThetaReadingOpt = READING,
    beta: Beta = 1.0, gamma: Gamma = DEFAULT_GAMMA, tmax: Tmax = 10, chain: ChainPath = None,
    D: DOpt = 5,
    policy: Annotated[PolicyOpt, typer.Option(help="Bob's policy.")] = PolicyOpt.mpi,
    steps: Annotated[int, typer.Option(help="Episode length.")] = 200,
    seed: Annotated[int, typer.Option(help="Seed of the episode.")] = 0,
    smoother: SmootherArg = SmootherOpt.exact, json_out: Json = False,
) -> None:
    """Eve's leakage L_E(n; D) over one simulated episode."""
    from goeformal.studies.reports import leakage_report

    src = common.source(states, theta, theta_reading, chain)
    prob = SchedulingProblem(src, beta=beta, gamma=gamma, t_max=tmax)
    common.emit(leakage_report(prob, policy=policy.value, D=D, n_steps=steps, seed=seed,
                         smoother=smoother.value), json_out)

