"""The ``goeformal`` command line (typer): the shell layer. Each command parses its
options, calls one API function and prints the result.

Every subcommand accepts ``--json`` (valid JSON on stdout and nothing else) and exits
non-zero with a one-line ``error: ...`` message on bad input, naming the option to change
(``--debug`` shows the traceback). Ctrl-C exits 130 (:mod:`goeformal._interrupt`).
"""

from __future__ import annotations

import json
import signal
import sys
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from goeformal._interrupt import Interrupt, handling_sigint
from goeformal.chains import DEFAULT_THETA_READING, MarkovSource, paper_chain
from goeformal.errors import InvalidArgument
from goeformal.scheduling import DEFAULT_GAMMA, SchedulingProblem

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Exact analysis of timing attacks on goal-oriented communication.",
)

Reading = StrEnum("Reading", {"printed": "printed", "inverse": "inverse"})
PolicyOpt = StrEnum("PolicyOpt", {"mpi": "mpi", "pp": "pp"})
SmootherOpt = StrEnum("SmootherOpt", {"exact": "exact", "paper": "paper"})
EveOpt = StrEnum("EveOpt", {"naive": "naive", "aware": "aware"})
PayoffOpt = StrEnum("PayoffOpt", {"accuracy": "accuracy", "entropy": "entropy"})
GameMethodOpt = StrEnum("GameMethodOpt", {"compact": "compact", "explicit": "explicit"})
BobOpt = StrEnum("BobOpt", {"history": "history", "stationary": "stationary"})
SolverOpt = StrEnum("SolverOpt", {"HIGHS": "HIGHS", "CLARABEL": "CLARABEL"})
BackendOpt = StrEnum("BackendOpt", {"local": "local", "dask": "dask"})

States = Annotated[int, typer.Option("--states", help="|S| of the paper's chain.")]
Theta = Annotated[float, typer.Option("--theta", help="Density decay θ > 0.")]
ThetaReadingOpt = Annotated[Reading, typer.Option(
    "--theta-reading", help="Exponent 1/θ (default, the paper's figures) or θ (erratum 9).")]
Beta = Annotated[float, typer.Option("--beta", help="Pull cost β >= 0.")]
Gamma = Annotated[float, typer.Option("--gamma", help="Discount 0 <= γ < 1.")]
Tmax = Annotated[int, typer.Option("--tmax", help="Largest interval T_max >= 1.")]
ChainPath = Annotated[Path | None, typer.Option(
    "--chain", help="Your own chain: JSON {'P': rows, 'mu0': ...} or .npy matrix.")]
DOpt = Annotated[int, typer.Option("--D", help="Eve's delay D >= 0.")]
SmootherArg = Annotated[SmootherOpt, typer.Option(help="Eve's smoother.")]
EveArg = Annotated[EveOpt, typer.Option(help="Eve's model of ADE.")]
Json = Annotated[bool, typer.Option("--json", help="Print JSON only.")]
READING = Reading(DEFAULT_THETA_READING)


def _source(states: int, theta: float, reading: Reading, chain: Path | None) -> MarkovSource:
    if chain is not None:
        return MarkovSource.from_file(chain)
    return paper_chain(states, theta, theta_reading=reading.value)


def _emit(obj: dict[str, Any], as_json: bool) -> None:
    if as_json:
        sys.stdout.write(json.dumps(obj, allow_nan=False) + "\n")
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(show_header=False)
    for k, v in obj.items():
        if isinstance(v, float):
            v = f"{v:.6g}"
        elif isinstance(v, list) and len(v) > 12 and all(isinstance(x, float) for x in v):
            v = "[" + ", ".join(f"{x:.3g}" for x in v[:12]) + ", ...]"
        table.add_row(str(k), str(v))
    Console().print(table)


@app.command()
def chain(
    states: States = 30, theta: Theta = 32.0, theta_reading: ThetaReadingOpt = READING,
    chain: ChainPath = None, json_out: Json = False,
    mixing_threshold: Annotated[float, typer.Option(help="TV threshold of the mixing time.")]
    = 0.25,
) -> None:
    """Summary of a chain: stationary law and entropy, period, irreducibility, mixing time."""
    _emit(_source(states, theta, theta_reading, chain).summary(mixing_threshold), json_out)


@app.command()
def schedule(
    states: States = 30, theta: Theta = 32.0, theta_reading: ThetaReadingOpt = READING,
    beta: Beta = 1.0, gamma: Gamma = DEFAULT_GAMMA, tmax: Tmax = 10, chain: ChainPath = None,
    json_out: Json = False,
) -> None:
    """Bob's MPI schedule σ, its rate and H(τ), and the best periodic polling.

    ``expected_reward`` is the exact long-run average reward per step."""
    from goeformal.studies.reports import schedule_report

    src = _source(states, theta, theta_reading, chain)
    _emit(schedule_report(SchedulingProblem(src, beta=beta, gamma=gamma, t_max=tmax)), json_out)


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

    src = _source(states, theta, theta_reading, chain)
    prob = SchedulingProblem(src, beta=beta, gamma=gamma, t_max=tmax)
    _emit(leakage_report(prob, policy=policy.value, D=D, n_steps=steps, seed=seed,
                         smoother=smoother.value), json_out)


@app.command()
def game(
    states: States = 3, theta: Theta = 32.0, theta_reading: ThetaReadingOpt = READING,
    beta: Beta = 1.0, gamma: Gamma = DEFAULT_GAMMA, tmax: Tmax = 3, chain: ChainPath = None,
    horizon: Annotated[int, typer.Option(help="Horizon N (steps 0..N-1).")] = 6, D: DOpt = 1,
    epsilon: Annotated[float, typer.Option(help="Weight ε >= 0 of Eve's score.")] = 1.0,
    payoff: Annotated[PayoffOpt, typer.Option(help="Eve's score.")] = PayoffOpt.accuracy,
    bob: Annotated[BobOpt | None, typer.Option(help="Bob's strategies: history-dependent "
                   "(default if his tree fits) or stationary σ.")] = None,
    method: Annotated[GameMethodOpt, typer.Option(help="LP form.")] = GameMethodOpt.compact,
    solver: Annotated[SolverOpt, typer.Option(help="LP solver.")] = SolverOpt.HIGHS,
    l_min: Annotated[float, typer.Option(help="ADE's L_min.")] = 0.4,
    l_max: Annotated[float, typer.Option(help="ADE's L_max.")] = 0.6,
    eve: EveArg = EveOpt.naive, json_out: Json = False,
) -> None:
    """Exact equilibrium of the finite Bob–Eve game over Bob's history-dependent (or stationary)
    strategies; the price of stationarity; gaps of MPI, PP, best pure σ, ADE (docs/game.md)."""
    from goeformal.game import TimingGame
    from goeformal.studies.game import game_report

    src = _source(states, theta, theta_reading, chain)
    g = TimingGame(src, horizon=horizon, D=D, beta=beta, epsilon=epsilon, t_max=tmax)
    _emit(game_report(g, gamma=gamma, l_min=l_min, l_max=l_max, eve=eve.value,
                      bob=None if bob is None else bob.value, method=method.value,
                      solver=solver.value, payoff=payoff.value), json_out)


@contextmanager
def _progress(enabled: bool):
    """A rich progress bar on stderr, started by the first report (not before validation)."""
    from contextlib import ExitStack

    with ExitStack() as stack:
        bar: list = []

        def report(done: int, total: int) -> None:
            if not bar:
                from rich.console import Console
                from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

                cols = (BarColumn(), TextColumn("{task.completed}/{task.total}"))
                p = stack.enter_context(Progress(TextColumn("episodes"), *cols,
                                                 TimeElapsedColumn(), console=Console(stderr=True)))
                bar.extend([p, p.add_task("episodes", total=total)])
            bar[0].update(bar[1], completed=done, total=total)

        yield report if enabled else None


def _reproduce(figures: tuple[str, ...], name: str, **o: Any) -> None:
    from goeformal.studies import Setting, reproduce

    chain = None if o["chain"] is None else str(o["chain"])
    base = Setting(theta_reading=o["theta_reading"].value, gamma=o["gamma"],
                   eve=o["eve"].value, smoother=o["smoother"].value, chain=chain)
    handler = signal.getsignal(signal.SIGINT)  # main's Ctrl-C count, polled by the study
    stop = handler.should_stop if isinstance(handler, Interrupt) else None
    with _progress(not o["json_out"]) as bar:
        res = reproduce(o["out"], quick=o["quick"], jobs=o["jobs"], backend=o["backend"].value,
                        scheduler=o["scheduler"], figures=figures, seed=o["seed"], base=base,
                        progress=bar, should_stop=stop, name=name)
    if o["json_out"]:
        return _emit(res.summary, True)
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


#: Library argument -> CLI option, where the option is not ``--<argument>``.
_OPTION_OF = {"n_states": "--states", "t_max": "--tmax", "n_steps": "--steps", "D": "--D",
              "path": "--chain", "P": "--chain", "mu0": "--chain", "figures": "WHICH"}


def _error_line(exc: Exception, command: str | None) -> str:
    """``error: --option: message`` when the refused argument is an option of the command."""
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    cmd = typer.main.get_command(app).commands.get(command or "")  # type: ignore[attr-defined]
    options = {o for p in getattr(cmd, "params", ()) for o in getattr(p, "opts", ())}
    if isinstance(exc, InvalidArgument):
        option = _OPTION_OF.get(exc.argument, "--" + exc.argument.replace("_", "-"))
        if option in options | {"WHICH"}:
            return f"error: {option}: {msg.removeprefix(exc.argument + ': ')}"
    return f"error: {msg}"


def _interrupted() -> int:
    print("error: interrupted", file=sys.stderr)
    return 130


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status (130 after Ctrl-C)."""
    try:
        with handling_sigint() as handler:
            return _main(argv, handler)
    except KeyboardInterrupt:  # a SIGINT after the command's own handling had finished
        return _interrupted()


def _main(argv: list[str] | None, handler: Interrupt) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    if debug:
        args.remove("--debug")
    args = args or ["--help"]
    try:
        rv = app(args=args, prog_name="goeformal", standalone_mode=False)
    except KeyboardInterrupt:
        return _interrupted()
    except Exception as exc:
        # typer >= 0.20 vendors click (typer._click): match its exceptions by class name.
        kinds = {c.__name__ for c in type(exc).__mro__}
        if "Abort" in kinds or (handler.count and not debug):
            return _interrupted()
        if "Exit" in kinds:
            return int(getattr(exc, "exit_code", 0) or 0)
        if debug:
            raise
        if "ClickException" in kinds:
            print(f"error: {exc.format_message().splitlines()[0]}", file=sys.stderr)  # type: ignore[attr-defined]
            return 2
        if isinstance(exc, ValueError | OSError | RuntimeError):
            print(_error_line(exc, args[0] if args else None), file=sys.stderr)
            return 1
        raise
    if handler.count:
        return _interrupted()
    # typer turns a KeyboardInterrupt inside a command into Exit(130) and, with
    # standalone_mode=False, *returns* that code: without this Ctrl-C would exit 0.
    if isinstance(rv, int) and not isinstance(rv, bool) and rv != 0:
        return _interrupted() if rv == 130 else rv
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
