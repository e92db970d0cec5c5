"""The analysis commands: ``chain``, ``schedule`` and ``leakage``."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from goeformal.cli import _common as common
from goeformal.cli._common import (
    READING,
    Beta,
    ChainPath,
    DOpt,
    EveArg,
    EveOpt,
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


PredictionOpt = StrEnum("PredictionOpt", {"interval": "interval", "pull": "pull"})

#: Episodes at least this long show a progress bar on stderr (also with --json).
PROGRESS_STEPS = 20_000


@app.command()
def leakage(
    states: States = 30, theta: Theta = 32.0, theta_reading: ThetaReadingOpt = READING,
    beta: Beta = 1.0, gamma: Gamma = DEFAULT_GAMMA, tmax: Tmax = 10, chain: ChainPath = None,
    D: DOpt = 5,
    policy: Annotated[PolicyOpt, typer.Option(help="Bob's policy.")] = PolicyOpt.mpi,
    steps: Annotated[int, typer.Option(help="Episode length.")] = 200,
    seed: Annotated[int, typer.Option(help="Seed of the episode.")] = 0,
    smoother: SmootherArg = SmootherOpt.exact,
    eve: EveArg = EveOpt.naive,
    l_min: Annotated[float, typer.Option("--l-min", help="ADE's L_min.")] = 0.4,
    l_max: Annotated[float, typer.Option("--l-max", help="ADE's L_max (and the 'above' share).")]
    = 0.6,
    period: Annotated[int | None, typer.Option(help="PP period (default: the best one).")]
    = None,
    ade_prediction: Annotated[PredictionOpt, typer.Option(
        "--ade-prediction", help="ADE's prediction: worst step of the interval, or its pull.")]
    = PredictionOpt.interval,
    trace: Annotated[Path | None, typer.Option(
        help="Write the per-step trace to this CSV; the JSON keeps the summary.")] = None,
    json_out: Json = False,
) -> None:
    """Eve's leakage L_E(n; D) over one simulated episode of MPI, PP or ADE."""
    from goeformal.studies.reports import leakage_report

    src = common.source(states, theta, theta_reading, chain)
    prob = SchedulingProblem(src, beta=beta, gamma=gamma, t_max=tmax)
    with common.progress(steps >= PROGRESS_STEPS, label="steps") as bar:
        rep = leakage_report(prob, policy=policy.value, D=D, n_steps=steps, seed=seed,
                             smoother=smoother.value, eve=eve.value, l_min=l_min, l_max=l_max,
                             period=period, prediction=ade_prediction.value, trace=trace,
                             progress=bar)
    common.emit(rep, json_out)
