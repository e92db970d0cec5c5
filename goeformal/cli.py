"""The ``goeformal`` command line (typer). Thin: parses, calls the API, prints.

Every subcommand accepts ``--json`` (valid JSON on stdout and nothing else) and exits
non-zero with a one-line ``error: ...`` message on bad input (``--debug`` shows the
traceback).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from goeformal.chains import MarkovSource, paper_chain
from goeformal.scheduling import (
    DEFAULT_GAMMA,
    SchedulingProblem,
    best_periodic,
    optimal_timing,
    policy_metrics,
    solve_mpi,
)

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Exact analysis of timing attacks on goal-oriented communication.",
)


class Reading(StrEnum):
    printed = "printed"
    inverse = "inverse"


class PolicyOpt(StrEnum):
    mpi = "mpi"
    pp = "pp"


class MethodOpt(StrEnum):
    exact = "exact"
    paper = "paper"


class EveOpt(StrEnum):
    naive = "naive"
    aware = "aware"


States = Annotated[int, typer.Option("--states", help="|S| of the paper's chain.")]
Theta = Annotated[float, typer.Option("--theta", help="Density decay θ > 0.")]
ThetaReadingOpt = Annotated[
    Reading, typer.Option("--theta-reading", help="Exponent θ as printed, or 1/θ (erratum 9).")
]
Beta = Annotated[float, typer.Option("--beta", help="Pull cost β >= 0.")]
Gamma = Annotated[float, typer.Option("--gamma", help="Discount 0 <= γ < 1.")]
Tmax = Annotated[int, typer.Option("--tmax", help="Largest interval T_max >= 1.")]
ChainPath = Annotated[
    Path | None,
    typer.Option("--chain", help="Your own chain: JSON {'P': rows, 'mu0': ...} or .npy matrix."),
]
Json = Annotated[bool, typer.Option("--json", help="Print JSON only.")]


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
    states: States = 30,
    theta: Theta = 32.0,
    theta_reading: ThetaReadingOpt = Reading.printed,
    chain: ChainPath = None,
    eps: Annotated[float, typer.Option(help="TV threshold of the mixing time.")] = 0.25,
    json_out: Json = False,
) -> None:
    """Summary of a chain: stationary law and entropy, period, irreducibility, mixing time."""
    src = _source(states, theta, theta_reading, chain)
    _emit(src.summary(eps), json_out)


def _schedule_summary(src: MarkovSource, beta: float, gamma: float, tmax: int) -> dict[str, Any]:
    prob = SchedulingProblem(src, beta, gamma, tmax)
    res = solve_mpi(prob).require_converged()
    m = policy_metrics(prob, res.policy)
    pp, pm = best_periodic(prob)
    return {
        "sigma": res.sigma.tolist(),
        "transmission_rate": m.transmission_rate,
        "entropy_tau": m.entropy_tau,
        "pp_period": int(pp.sigma[0]),
        "expected_reward": {"mpi": m.average_reward, "pp": pm.average_reward},
        "discounted_value": {"mpi": m.discounted_value, "pp": pm.discounted_value},
        "bob_accuracy": {"mpi": m.bob_accuracy, "pp": pm.bob_accuracy},
        "mpi_iterations": res.iterations,
        "mpi_converged": res.converged,
        "mpi_tolerance": res.tolerance,
        "mpi_message": res.message,
        "bellman_residual": res.bellman_residual,
        "gamma": gamma,
        "beta": beta,
        "t_max": tmax,
    }


@app.command()
def schedule(
    states: States = 30,
    theta: Theta = 32.0,
    theta_reading: ThetaReadingOpt = Reading.printed,
    beta: Beta = 1.0,
    gamma: Gamma = DEFAULT_GAMMA,
    tmax: Tmax = 10,
    chain: ChainPath = None,
    json_out: Json = False,
) -> None:
    """Bob's MPI schedule σ, its rate and H(τ), and the best periodic polling.

    ``expected_reward`` is the exact long-run average reward per step."""
    src = _source(states, theta, theta_reading, chain)
    _emit(_schedule_summary(src, beta, gamma, tmax), json_out)


@app.command()
def leakage(
    states: States = 30,
    theta: Theta = 32.0,
    theta_reading: ThetaReadingOpt = Reading.printed,
    beta: Beta = 1.0,
    gamma: Gamma = DEFAULT_GAMMA,
    tmax: Tmax = 10,
    chain: ChainPath = None,
    D: Annotated[int, typer.Option("--D", help="Delay D >= 0.")] = 5,
    policy: Annotated[PolicyOpt, typer.Option(help="Bob's policy.")] = PolicyOpt.mpi,
    steps: Annotated[int, typer.Option(help="Episode length.")] = 200,
    seed: Annotated[int, typer.Option(help="Seed of the episode.")] = 0,
    method: Annotated[MethodOpt, typer.Option(help="Eve's smoother.")] = MethodOpt.exact,
    json_out: Json = False,
) -> None:
    """Eve's leakage L_E(n; D) over one simulated episode."""
    from goeformal.experiments import simulate

    src = _source(states, theta, theta_reading, chain)
    prob = SchedulingProblem(src, beta, gamma, tmax)
    pol = optimal_timing(prob) if policy is PolicyOpt.mpi else best_periodic(prob)[0]
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    res = simulate(src, pol, steps, np.random.default_rng(seed), beta=beta, D=D,
                   method=method.value)
    s = res.summary()
    out = {
        "mean_leakage": s["mean_leakage"],
        "max_leakage": s["max_leakage"],
        "eve_accuracy": s["eve_accuracy"],
        "bob_accuracy": s["bob_accuracy"],
        "mean_reward": s["mean_reward"],
        "transmission_rate": s["transmission_rate"],
        "policy": policy.value,
        "sigma": pol.sigma.tolist(),
        "method": method.value,
        "leakage": res.leakage.tolist(),
    }
    _emit(out, json_out)


class PayoffOpt(StrEnum):
    accuracy = "accuracy"
    entropy = "entropy"


class GameMethodOpt(StrEnum):
    compact = "compact"
    explicit = "explicit"


class SolverOpt(StrEnum):
    HIGHS = "HIGHS"
    CLARABEL = "CLARABEL"


@app.command()
def game(
    states: States = 3,
    theta: Theta = 32.0,
    theta_reading: ThetaReadingOpt = Reading.printed,
    beta: Beta = 1.0,
    gamma: Gamma = DEFAULT_GAMMA,
    tmax: Tmax = 3,
    chain: ChainPath = None,
    horizon: Annotated[int, typer.Option(help="Horizon N (steps 0..N-1).")] = 6,
    D: Annotated[int, typer.Option("--D", help="Eve's delay D >= 0.")] = 1,
    epsilon: Annotated[float, typer.Option(help="Weight ε >= 0 of Eve's score.")] = 1.0,
    payoff: Annotated[PayoffOpt, typer.Option(help="Eve's score.")] = PayoffOpt.accuracy,
    method: Annotated[GameMethodOpt, typer.Option(help="LP form.")] = GameMethodOpt.compact,
    solver: Annotated[SolverOpt, typer.Option(help="LP solver.")] = SolverOpt.HIGHS,
    l_min: Annotated[float, typer.Option(help="ADE's L_min.")] = 0.4,
    l_max: Annotated[float, typer.Option(help="ADE's L_max.")] = 0.6,
    eve: Annotated[EveOpt, typer.Option(help="Eve's model of ADE.")] = EveOpt.naive,
    json_out: Json = False,
) -> None:
    """Exact equilibrium of the finite Bob–Eve game (Theorem 1) and the gaps of MPI, the
    best PP, the best pure σ and ADE to its value (docs/game.md)."""
    from goeformal.countermeasures import ADE, ade_chooser
    from goeformal.game import TimingGame, benchmark

    src = _source(states, theta, theta_reading, chain)
    g = TimingGame(src, horizon, D, beta, epsilon, tmax)
    prob = SchedulingProblem(src, beta, gamma, tmax)
    ade = ADE(optimal_timing(prob), int(best_periodic(prob)[0].sigma[0]), l_min, l_max, D,
              eve.value)
    # ADE switches on the leakage 1 - H(φ)/H(μ), undefined when μ is a point mass (a one-state
    # chain, or every state but one transient): the game is still solved, without ADE.
    chooser = ade_chooser(src, ade) if src.stationary_entropy > 0 else None
    res = benchmark(g, chooser=chooser, method=method.value, solver=solver.value,
                    gamma=gamma, payoff=payoff.value)
    if chooser is None:
        res["ade_skipped"] = "H(μ) = 0: the leakage that drives ADE is undefined"
    _emit(res, json_out)


# --------------------------------------------------------------------------- reproduce


def _checkpoint() -> None:
    """Raise ``KeyboardInterrupt`` if a Ctrl-C has arrived during this CLI call.

    Python can swallow the ``KeyboardInterrupt`` that a SIGINT raises: one landing in an
    at-fork callback while the worker pool starts is printed as "Exception ignored in
    <function _releaseLock>" and the run goes on. :class:`_Interrupt` counts every SIGINT,
    so polling it at the safe points (each finished episode, each stage, before a result
    file is committed) stops the run even then."""
    handler = signal.getsignal(signal.SIGINT)
    if isinstance(handler, _Interrupt) and handler.count:
        raise KeyboardInterrupt


def _write_csv(rows: list[dict], path: Path) -> None:
    """Write atomically (temporary name, then rename): no half-written file on Ctrl-C."""
    _checkpoint()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with tmp.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        _checkpoint()
        os.replace(tmp, path)
    except BaseException:  # Ctrl-C included: leave no half-written .tmp behind
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def _progress(total: int, enabled: bool):
    if not enabled:
        yield lambda k: None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/"
                  "{task.total}"), TimeElapsedColumn(), transient=False,
                  console=__import__("rich.console").console.Console(stderr=True)) as p:
        task = p.add_task("episodes", total=total)
        yield lambda k: p.advance(task, k)


Quick = Annotated[bool, typer.Option("--quick", help="2 episodes x 100 steps (< 1 min).")]
Out = Annotated[Path, typer.Option(help="Output folder.")]
Jobs = Annotated[int, typer.Option(help="Worker processes.")]
Seed = Annotated[int, typer.Option(help="Root seed.")]
EveArg = Annotated[EveOpt, typer.Option(help="Eve's model of ADE.")]
MethodArg = Annotated[MethodOpt, typer.Option(help="Eve's smoother.")]
BackendArg = Annotated[str, typer.Option(help="local or dask.")]
SchedulerArg = Annotated[str | None, typer.Option(help="Dask scheduler address.")]
FIGURES = ("2", "3", "4-6", "7")


def _make_figures(
    which: tuple[str, ...], *, quick: bool, out: Path, jobs: int, seed: int,
    theta_reading: Reading, gamma: float, eve: EveOpt, method: MethodOpt, backend: str,
    scheduler: str | None, chain: Path | None, show_progress: bool,
) -> dict[str, Any]:
    from goeformal import experiments as ex
    from goeformal import plots

    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    # Validate the sweep options before any work (not after Figs. 2-3 are written).
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if backend not in ("local", "dask"):
        raise ValueError(f"backend must be 'local' or 'dask', got {backend!r}")
    if backend == "dask" and not scheduler:
        raise ValueError("scheduler: backend='dask' needs a scheduler address")
    if chain is not None and ({"2", "4-6"} & set(which)):
        raise ValueError("chain: Figs. 2 and 4-6 sweep θ of the paper's chain; use --chain "
                         "with 'figure 3' or 'figure 7'")
    if chain is not None:
        MarkovSource.from_file(chain)  # a bad file fails now, not inside the sweep
    n_ep, n_steps = (2, 100) if quick else (10, 200)
    base = ex.Setting(theta_reading=theta_reading.value, gamma=gamma, eve=eve.value,
                      method=method.value, chain=None if chain is None else str(chain))
    t0 = time.perf_counter()
    summary: dict[str, Any] = {"quick": quick, "n_episodes": n_ep, "n_steps": n_steps,
                               "setting": ex.setting_dict(base), "figures": []}
    figs: list[Path] = summary["figures"]
    if "2" in which:
        _checkpoint()
        fig2 = ex.figure2_table(base=base)
        _write_csv(fig2, out / "fig2_schedule.csv")
        figs.append(plots.plot_figure2(fig2, out))
    if "3" in which:
        _checkpoint()
        fig3 = ex.figure3_table(base, n_steps=200, seed=seed)
        _write_csv(fig3, out / "fig3_leakage_episode.csv")
        figs.append(plots.plot_figure3(fig3, out, base.l_min, base.l_max))
    total = n_ep * ((3 * len(ex.THETAS) * len(ex.BETAS) if "4-6" in which else 0)
                    + (12 if "7" in which else 0))
    opts = {"jobs": jobs, "backend": backend, "scheduler": scheduler}
    with _progress(total, show_progress and total > 0) as bar:

        def adv(k: int) -> None:
            _checkpoint()
            bar(k)

        if "4-6" in which:
            _checkpoint()
            grid = ex.grid_table(n_ep, n_steps, seed, base=base, progress=adv, **opts)
            _write_csv(grid, out / "fig4-6_grid.csv")
            figs += [plots.plot_grid(grid, out, pol, k)
                     for pol, k in (("pp", 4), ("mpi", 5), ("ade", 6))]
            summary["grid_mean"] = {
                p: {k: float(np.mean([r[k] for r in grid if r["policy"] == p]))
                    for k in ("mean_leakage", "mean_reward", "bob_accuracy", "eve_accuracy")}
                for p in ("pp", "mpi", "ade")
            }
        if "7" in which:
            _checkpoint()
            fig7 = ex.fig7_table(n_ep, n_steps, seed, base=base, progress=adv, **opts)
            _write_csv(fig7, out / "fig7_delay.csv")
            figs.append(plots.plot_delay(fig7, out))
            summary["fig7"] = [
                {k: r[k] for k in ("policy", "D", "mean_leakage", "mean_leakage_std",
                                   "mean_reward", "mean_reward_std")} for r in fig7
            ]
    summary["figures"] = [str(p) for p in figs]
    summary["wall_time_s"] = time.perf_counter() - t0
    return summary


def _finish(summary: dict[str, Any], out: Path, name: str, json_out: bool) -> None:
    tmp = out / f"{name}.json.tmp"
    try:
        _checkpoint()
        tmp.write_text(json.dumps(summary, indent=2))
        _checkpoint()
        os.replace(tmp, out / f"{name}.json")
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if json_out:
        _emit(summary, True)
    else:
        print(f"wrote {len(summary['figures'])} figures and their tables to {out}/ in "
              f"{summary['wall_time_s']:.1f} s", file=sys.stderr)


@app.command()
def reproduce(
    quick: Quick = False,
    out: Out = Path("results"),
    jobs: Jobs = 1,
    seed: Seed = 0,
    theta_reading: ThetaReadingOpt = Reading.inverse,
    gamma: Gamma = DEFAULT_GAMMA,
    eve: EveArg = EveOpt.naive,
    method: MethodArg = MethodOpt.exact,
    backend: BackendArg = "local",
    scheduler: SchedulerArg = None,
    chain: ChainPath = None,
    json_out: Json = False,
) -> None:
    """Reproduce Figs. 2–7 of the paper: CSV tables and PNG/PDF figures in OUT.

    The default θ reading is ``inverse`` (exponent 1/θ), the one the paper's figures were
    made with (docs/reproduction.md). ``--chain`` is refused: the θ grid needs the
    paper's chain (use ``figure 3`` / ``figure 7`` with your chain)."""
    summary = _make_figures(
        FIGURES, quick=quick, out=out, jobs=jobs, seed=seed, theta_reading=theta_reading,
        gamma=gamma, eve=eve, method=method, backend=backend, scheduler=scheduler,
        chain=chain, show_progress=not json_out,
    )
    _finish(summary, out, "summary", json_out)


@app.command()
def figure(
    which: Annotated[str, typer.Argument(help="2, 3, 4-6 or 7.")],
    quick: Quick = False,
    out: Out = Path("results"),
    jobs: Jobs = 1,
    seed: Seed = 0,
    theta_reading: ThetaReadingOpt = Reading.inverse,
    gamma: Gamma = DEFAULT_GAMMA,
    eve: EveArg = EveOpt.naive,
    method: MethodArg = MethodOpt.exact,
    backend: BackendArg = "local",
    scheduler: SchedulerArg = None,
    chain: ChainPath = None,
    json_out: Json = False,
) -> None:
    """One of the paper's figures (CSV + PNG/PDF in OUT): 2, 3, 4-6 or 7."""
    if which not in FIGURES:
        raise ValueError(f"which must be one of {', '.join(FIGURES)}, got {which!r}")
    summary = _make_figures(
        (which,), quick=quick, out=out, jobs=jobs, seed=seed, theta_reading=theta_reading,
        gamma=gamma, eve=eve, method=method, backend=backend, scheduler=scheduler,
        chain=chain, show_progress=not json_out,
    )
    _finish(summary, out, f"figure{which}", json_out)


# --------------------------------------------------------------------------- entry point


class _Interrupt:
    """SIGINT handler for one CLI call (installed by :func:`main`, restored after it).

    The first SIGINT raises ``KeyboardInterrupt`` as Python's default handler does; later ones
    are counted but ignored, so the clean-up that the first one started (temporary files
    removed, worker pool shut down) cannot itself be cut short. The flag also lets
    :func:`main` report an interruption that a library turned into another exception on its
    way up: matplotlib's C++ transforms, for one, re-raise a ``KeyboardInterrupt`` that lands
    inside them as ``ValueError: Invalid affine transformation matrix``.
    """

    def __init__(self) -> None:
        self.count = 0

    def __call__(self, signum: int, frame: object) -> None:
        self.count += 1
        if self.count == 1:
            raise KeyboardInterrupt


# The library's errors name its own arguments; where a CLI option sets that argument under
# another name, the one-line message says which option to change.
_OPTION_OF = {
    "n_states": "--states",
    "t_max": "--tmax",
    "n_steps": "--steps",
    "l_min": "--l-min",
    "l_max": "--l-max",
}


def _error_line(exc: Exception) -> str:
    msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    option = _OPTION_OF.get(msg.split(" ", 1)[0])
    return f"error: {option}: {msg}" if option else f"error: {msg}"


def _interrupted() -> int:
    print("error: interrupted", file=sys.stderr)
    return 130


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status (130 after Ctrl-C)."""
    handler = _Interrupt()
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGINT, handler)
    try:
        return _main(argv, handler)
    except KeyboardInterrupt:
        # A SIGINT that arrived after the command's own handling had finished.
        return _interrupted()
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _main(argv: list[str] | None, handler: _Interrupt) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    if debug:
        args.remove("--debug")
    if not args:
        args = ["--help"]
    try:
        rv = app(args=args, prog_name="goeformal", standalone_mode=False)
    except KeyboardInterrupt:
        return _interrupted()
    except Exception as exc:
        # typer >= 0.20 vendors click (typer._click), so its exceptions are matched by
        # class name rather than by importing a private module.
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
            print(_error_line(exc), file=sys.stderr)
            return 1
        raise
    if handler.count:
        return _interrupted()
    # typer >= 0.2x turns a KeyboardInterrupt inside a command into Exit(130) and, with
    # standalone_mode=False, *returns* that code instead of raising: without this check
    # Ctrl-C would exit 0 with no message.
    if isinstance(rv, int) and not isinstance(rv, bool) and rv != 0:
        return _interrupted() if rv == 130 else rv
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
