"""The ``reproduce`` and ``figure`` commands: the paper's figures and their tables."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from goeformal._interrupt import Interrupt
from goeformal.cli import _common as common
from goeformal.cli._common import (
    READING,
    BackendOpt,
    ChainPath,
    EveArg,
    EveOpt,
    Gamma,
    Json,
    SmootherArg,
    SmootherOpt,
    ThetaReadingOpt,
    app,
)
from goeformal.scheduling import DEFAULT_GAMMA

__all__ = ["figure", "reproduce"]


def _reproduce(figures: tuple[str, ...], name: str, **o: Any) -> None:
    from goeformal.studies import Setting, reproduce

    chain = None if o["chain"] is None else str(o["chain"])
    base = Setting(theta_reading=o["theta_reading"].value, gamma=o["gamma"],
                   eve=o["eve"].value, smoother=o["smoother"].value, chain=chain)
    handler = signal.getsignal(signal.SIGINT)  # main's Ctrl-C count, polled by the study
    stop = handler.should_stop if isinstance(handler, Interrupt) else None
    with common.progress(not o["json_out"]) as bar:
        res = reproduce(o["out"], quick=o["quick"], jobs=o["jobs"], backend=o["backend"].value,
                        scheduler=o["scheduler"], figures=figures, seed=o["seed"], base=base,
                        progress=bar, should_stop=stop, name=name)
    if o["json_out"]:
        return common.emit(res.summary, True)
    print(f"wrote {len(res.figures)} figures and their tables to {o['out']}/ in "
          f"{res.wall_time_s:.1f} s", file=sys.stderr)


Quick = Annotated[bool, typer.Option("--quick", help="2 episodes x 100 steps (< 1 min).")]
Out = Annotated[Path, typer.Option(help="Output folder.")]
Jobs = Annotated[int, typer.Option(help="Worker processes.")]
Seed = Annotated[int, typer.Option(help="Root seed.")]
Backend = Annotated[BackendOpt, typer.Option(help="local or dask.")]
Scheduler = Annotated[str | None, typer.Option(help="Dask scheduler address.")]


@app.command()
def reproduce(
    quick: Quick = False, out: Out = Path("results"), jobs: Jobs = 1, seed: Seed = 0,
    theta_reading: ThetaReadingOpt = READING, gamma: Gamma = DEFAULT_GAMMA,
    eve: EveArg = EveOpt.naive, smoother: SmootherArg = SmootherOpt.exact,
    backend: Backend = BackendOpt.local, scheduler: Scheduler = None, chain: ChainPath = None,
    json_out: Json = False,
) -> None:
    """Reproduce Figs. 2–7 of the paper: CSV tables and PNG/PDF figures in OUT.

    ``--chain`` is refused: the θ grid needs the paper's chain (use ``figure 3`` /
    ``figure 7`` with your chain)."""
    _reproduce(("2", "3", "4-6", "7"), "summary", **locals())


@app.command()
def figure(
    which: Annotated[str, typer.Argument(help="2, 3, 4-6 or 7.")],
    quick: Quick = False, out: Out = Path("results"), jobs: Jobs = 1, seed: Seed = 0,
    theta_reading: ThetaReadingOpt = READING, gamma: Gamma = DEFAULT_GAMMA,
    eve: EveArg = EveOpt.naive, smoother: SmootherArg = SmootherOpt.exact,
    backend: Backend = BackendOpt.local, scheduler: Scheduler = None, chain: ChainPath = None,
    json_out: Json = False,
) -> None:
    """One of the paper's figures (CSV + PNG/PDF in OUT): 2, 3, 4-6 or 7."""
    opts = locals()
    _reproduce((opts.pop("which"),), f"figure{which}", **opts)

