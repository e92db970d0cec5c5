"""Benchmarks of Bob's schedulers against the game value, and the Theorem 1 scaling study."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from goeformal._validation import check_choice, check_int, check_real, check_type
from goeformal.chains import MarkovSource, random_ergodic
from goeformal.countermeasures import ADE, ade_chooser
from goeformal.errors import InvalidArgument
from goeformal.game import (
    DEFAULT_MAX_ENTRIES,
    Chooser,
    GameTables,
    TimingGame,
    entropy_guarantee,
    evaluate_history_dependent,
    game_tables,
    payoff_matrix_shape,
    policy_label,
    solve_compact,
    solve_entropy_game,
    solve_equilibrium,
    solve_explicit,
)
from goeformal.game.lp import LPSolver
from goeformal.scheduling import (
    DEFAULT_GAMMA,
    Baselines,
    SchedulingProblem,
    TimingPolicy,
    schedule_baselines,
)
from goeformal.studies.files import save_figure, write_csv

__all__ = [
    "SCALING_FIELDS",
    "benchmark",
    "game_report",
    "policy_index",
    "pure_guarantees",
    "scaling_study",
]


def policy_index(sigma: Sequence[int] | np.ndarray | TimingPolicy, t_max: int) -> int:
    """Row of ``σ`` in :meth:`TimingGame.policies` (lexicographic, last state fastest)."""
    sig = sigma.sigma if isinstance(sigma, TimingPolicy) else np.asarray(sigma)
    idx = 0
    for v in np.asarray(sig).ravel():
        idx = idx * t_max + int(v) - 1
    return idx


def pure_guarantees(tables: GameTables) -> np.ndarray:
    """What every pure policy guarantees: ``R_σ - ε sum_{t,o} max_s W_σ[t, o, s]``."""
    return tables.reward - tables.game.epsilon * tables.flat_joint.max(axis=2).sum(axis=1)


def benchmark(
    game: TimingGame,
    *,
    chooser: Chooser | None = None,
    method: str = "compact",
    solver: LPSolver = "HIGHS",
    gamma: float = DEFAULT_GAMMA,
    tables: GameTables | None = None,
    payoff: str = "accuracy",
    baselines: Baselines | None = None,
) -> dict[str, Any]:
    """How far Bob's schedulers are from the game value (what each *guarantees* against
    an Eve who knows it and best-responds exactly).

    Schedulers: MPI's ``σ`` (:func:`~goeformal.scheduling.solve_mpi` on the discounted
    MDP with the same ``β``, ``T_max`` and discount ``gamma``), the best periodic policy
    (:func:`~goeformal.scheduling.best_periodic`), the best pure ``σ`` of the game, and
    optionally a history-dependent ``chooser`` (e.g. ADE) evaluated by
    :func:`~goeformal.game.evaluate_history_dependent`.

    ``payoff="accuracy"`` is the game of correct guesses (LP, ``method`` and ``solver``
    apply); ``payoff="entropy"`` the log-score game (:func:`solve_entropy_game`, conic
    solver CLARABEL), where every scheduler's guarantee is its reward plus ε times Eve's
    exact conditional entropy.

    ``baselines`` (:func:`~goeformal.scheduling.schedule_baselines` on the game's chain,
    ``β`` and ``T_max``) saves re-solving MPI when the caller has them already (the CLI
    builds ADE from the same ones); by default they are built with discount ``gamma``.

    Returns
    -------
    dict
        JSON-ready: ``value``, ``bob_strategy`` (policy label -> probability),
        ``certificate`` (``primal``, ``dual``, ``duality_gap``, ``max_deviation_gain``,
        ``passed``), ``guaranteed``, ``gaps`` (``value - guaranteed``) and ``ratios``
        (``guaranteed / value`` when ``value > 0``, else ``None``), each keyed
        ``mpi``, ``pp``, ``best_pure``, ``ade`` (``ade`` ``None`` without a chooser),
        ``policies`` (labels of the stationary schedulers) and ``game`` (parameters).
        A history-dependent strategy is outside the game's strategy set, so its gap may be
        negative.

    Examples
    --------
    >>> from goeformal.chains import MarkovSource
    >>> src = MarkovSource([[0.8, 0.2, 0.0], [0.1, 0.6, 0.3], [0.3, 0.0, 0.7]])
    >>> b = benchmark(TimingGame(src, horizon=3, D=1, beta=0.3, epsilon=1.0, t_max=2))
    >>> round(b["value"], 6), b["certificate"]["passed"], b["policies"]["mpi"]
    (0.630833, True, '2,1,1')
    >>> {k: round(v, 4) for k, v in b["gaps"].items() if v is not None}
    {'mpi': 0.6008, 'pp': 0.0058, 'best_pure': 0.0058}
    """
    check_type(game, "game", TimingGame)
    if chooser is not None and not callable(chooser):
        raise InvalidArgument(
            "chooser", f"chooser must be callable or None, got {type(chooser).__name__}"
        )
    check_real(gamma, "gamma", low=0.0, high=1.0, high_open=True)
    check_choice(payoff, "payoff", ("accuracy", "entropy"))
    tab = game_tables(game) if tables is None else tables
    if payoff == "accuracy":
        eq = solve_equilibrium(game, method=method, solver=solver, tables=tab)  # type: ignore[arg-type]
        pure = pure_guarantees(tab)
    else:
        eq = solve_entropy_game(game, tables=tab)
        B = len(tab.policies)
        pure = np.array([entropy_guarantee(tab, np.eye(B)[i]) for i in range(B)])
    if baselines is None:
        baselines = schedule_baselines(
            SchedulingProblem(game.source, beta=game.beta, gamma=gamma, t_max=game.t_max)
        )
    else:
        check_type(baselines, "baselines", Baselines)
        bp = baselines.problem
        if bp.source is not game.source or bp.beta != game.beta or bp.t_max != game.t_max:
            raise InvalidArgument(
                "baselines", "baselines must be built on the game's source, beta and t_max"
            )
        gamma = bp.gamma
    mpi, pp = baselines.sigma, baselines.pp
    best = int(np.argmax(pure))
    guaranteed: dict[str, float | None] = {
        "mpi": float(pure[policy_index(mpi, game.t_max)]),
        "pp": float(pure[policy_index(pp, game.t_max)]),
        "best_pure": float(pure[best]),
        "ade": None,
    }
    if chooser is not None:
        ev = evaluate_history_dependent(game, chooser)
        guaranteed["ade"] = ev.guaranteed_payoff if payoff == "accuracy" else ev.entropy_payoff
    v = eq.value
    gaps = {k: (None if g is None else v - g) for k, g in guaranteed.items()}
    ratios = {k: (None if g is None or not v > 0 else g / v) for k, g in guaranteed.items()}
    c = eq.certificate
    return {
        "value": v,
        "bob_strategy": eq.bob_support(),
        "certificate": {
            "primal": c.primal,
            "dual": c.dual,
            "duality_gap": c.duality_gap,
            "max_deviation_gain": c.max_deviation_gain,
            "passed": c.passed,
        },
        "guaranteed": guaranteed,
        "gaps": gaps,
        "ratios": ratios,
        "policies": {
            "mpi": policy_label(mpi),
            "pp": policy_label(pp),
            "best_pure": policy_label(tab.policies[best]),
        },
        "game": {
            "n_states": game.n_states,
            "horizon": game.horizon,
            "D": game.D,
            "beta": game.beta,
            "epsilon": game.epsilon,
            "t_max": game.t_max,
            "gamma": gamma,
            "method": eq.method,
            "solver": eq.solver,
            "payoff": payoff,
        },
    }


#: Columns of the scaling table written by :func:`scaling_study`.
SCALING_FIELDS = (
    "n_states",
    "t_max",
    "horizon",
    "D",
    "n_policies",
    "n_observations",
    "explicit_rows",
    "explicit_cols_log10",
    "explicit_entries_log10",
    "explicit_solved",
    "explicit_time_s",
    "explicit_value",
    "compact_variables",
    "compact_constraints",
    "tables_time_s",
    "compact_time_s",
    "compact_value",
    "compact_certified",
    "compact_max_deviation_gain",
    "entropy_time_s",
    "entropy_value",
)


def _timed(fn: Any) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def scaling_study(
    out_dir: str | Path,
    *,
    n_states: Sequence[int] = (2, 3, 4, 5, 6, 7),
    t_max: Sequence[int] = (2, 3),
    horizon: int = 4,
    D: int = 1,
    beta: float = 0.6,
    epsilon: float = 0.5,
    seed: int = 0,
    max_entries: int = DEFAULT_MAX_ENTRIES,
    max_policies: int = 5_000,
    entropy_max_policies: int = 1_000,
    stem: str = "game_scaling",
) -> list[dict[str, Any]]:
    """Theorem 1 evidence: LP sizes and solve times against ``|S|`` and ``T_max``.

    For each ``(|S|, T_max)`` on the grid, a random ergodic chain
    (:func:`~goeformal.chains.random_ergodic`, seed ``seed + |S|``) and the game
    ``(horizon, D, β, ε)``: Bob's policy count ``T_max^|S|``, Eve's information sets
    ``sum_t K_t``, the explicit matrix size ``T_max^|S| x |S|^(sum K_t)`` and the compact
    LP size; the explicit LP is solved when it has at most ``max_entries`` entries, the
    compact LP when ``T_max^|S| <= max_policies``, the entropy program when
    ``T_max^|S| <= entropy_max_policies``. Writes ``{stem}.csv``, ``{stem}.png`` and
    ``{stem}.pdf`` to ``out_dir``; returns the rows.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    horizon = check_int(horizon, "horizon", low=1)
    max_policies = check_int(max_policies, "max_policies", low=1)
    rows: list[dict[str, Any]] = []
    for S in n_states:
        S = check_int(S, "n_states", low=1)
        for T in t_max:
            T = check_int(T, "t_max", low=1)
            src = MarkovSource(random_ergodic(S, seed + S))
            game = TimingGame(src, horizon=horizon, D=D, beta=beta, epsilon=epsilon, t_max=T)
            row: dict[str, Any] = dict.fromkeys(SCALING_FIELDS)
            row.update(n_states=S, t_max=T, horizon=horizon, D=D, n_policies=T**S)
            if T**S > max_policies:
                rows.append(row)
                continue
            tab, t_tab = _timed(lambda g=game: game_tables(g, max_policies=max_policies))
            r, c = payoff_matrix_shape(tab)
            K = tab.n_observations
            row.update(
                n_observations=K,
                explicit_rows=r,
                explicit_cols_log10=K * math.log10(S),
                explicit_entries_log10=math.log10(r) + K * math.log10(S),
                compact_variables=r + K,
                compact_constraints=K * S + 1,
                tables_time_s=t_tab,
            )
            eq, t_c = _timed(lambda tb=tab: solve_compact(tb))
            row.update(
                compact_time_s=t_c,
                compact_value=eq.value,
                compact_certified=eq.certificate.passed,
                compact_max_deviation_gain=eq.certificate.max_deviation_gain,
            )
            row["explicit_solved"] = r * c <= max_entries
            if row["explicit_solved"]:
                ex, t_e = _timed(lambda tb=tab: solve_explicit(tb, max_entries=max_entries))
                row.update(explicit_time_s=t_e, explicit_value=ex.value)
            if r <= entropy_max_policies:
                en, t_h = _timed(lambda g=game, tb=tab: solve_entropy_game(g, tables=tb))
                row.update(entropy_time_s=t_h, entropy_value=en.value)
            rows.append(row)
    write_csv(
        [{k: ("" if v is None else v) for k, v in row.items()} for row in rows],
        out / f"{stem}.csv", fieldnames=SCALING_FIELDS,
    )
    _plot_scaling(rows, out, stem)
    return rows


def _plot_scaling(rows: list[dict[str, Any]], out: Path, stem: str) -> None:
    from matplotlib.figure import Figure  # no pyplot: no global figure state

    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for n, T in enumerate(sorted({r["t_max"] for r in rows})):
        col = f"C{n}"
        sel = [r for r in rows if r["t_max"] == T]
        ok = [r for r in sel if r["explicit_entries_log10"] is not None]
        ax1.plot([r["n_states"] for r in sel], [math.log10(r["n_policies"]) for r in sel],
                 "o-", color=col, label=f"T_max={T}: Bob policies T_max^|S|")
        ax1.plot([r["n_states"] for r in ok], [r["explicit_entries_log10"] for r in ok],
                 "s--", color=col, label=f"T_max={T}: explicit matrix entries")
        ax1.plot([r["n_states"] for r in ok],
                 [math.log10(r["compact_variables"] * r["compact_constraints"]) for r in ok],
                 "^:", color=col, label=f"T_max={T}: compact LP variables x constraints")
        for key, style, name in (
            ("explicit_time_s", "s--", "explicit (Dantzig)"),
            ("compact_time_s", "o-", "compact LP (+ tables)"),
            ("entropy_time_s", "^:", "entropy (exp cone)"),
        ):
            pts = [r for r in sel if r[key] is not None]
            if not pts:
                continue
            extra = [r["tables_time_s"] if key == "compact_time_s" else 0.0 for r in pts]
            ax2.plot([r["n_policies"] for r in pts],
                     [r[key] + e for r, e in zip(pts, extra, strict=True)],
                     style, color=col, label=f"T_max={T}: {name}")
    ax1.set_xlabel("|S|")
    ax1.set_ylabel("log10 size")
    ax1.set_title("Sizes (Theorem 1: Bob has T_max^|S| policies)")
    ax1.legend(fontsize=6.5)
    ax2.set_xscale("log")
    ax2.set_yscale("log")
    ax2.set_xlabel("Bob's policies T_max^|S|")
    ax2.set_ylabel("wall time [s]")
    ax2.set_title("Exact solve time (certified)")
    ax2.legend(fontsize=6.5)
    save_figure(fig, out, stem, dpi=130)


def game_report(
    game: TimingGame,
    *,
    gamma: float = DEFAULT_GAMMA,
    l_min: float = 0.4,
    l_max: float = 0.6,
    eve: str = "naive",
    method: str = "compact",
    solver: LPSolver = "HIGHS",
    payoff: str = "accuracy",
) -> dict[str, Any]:
    """The CLI's ``game`` report: :func:`benchmark` with ADE plugged in, MPI solved once.

    ADE switches on the leakage ``1 - H(φ)/H(μ)``, undefined when ``μ`` is a point mass (a
    one-state chain, or every state but one transient): the game is still solved then,
    without ADE, and the report says so under ``ade_skipped``.
    """
    check_type(game, "game", TimingGame)
    base = schedule_baselines(
        SchedulingProblem(game.source, beta=game.beta, gamma=gamma, t_max=game.t_max)
    )
    ade = ADE.from_baselines(base, l_min=l_min, l_max=l_max, D=game.D, eve=eve)
    chooser = ade_chooser(game.source, ade) if game.source.stationary_entropy > 0 else None
    res = benchmark(game, chooser=chooser, method=method, solver=solver, payoff=payoff,
                    baselines=base)
    if chooser is None:
        res["ade_skipped"] = "H(μ) = 0: the leakage that drives ADE is undefined"
    return res
