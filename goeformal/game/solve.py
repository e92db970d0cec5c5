"""One entry point to the game's equilibria: :func:`solve_equilibrium`.

``bob="stationary"`` solves the game over mixtures of stationary timing policies ``σ``
(the compact LP or Dantzig's explicit LP, :mod:`goeformal.game.lp`, or the double oracle
of :mod:`goeformal.game.double_oracle` when Bob's ``T_max^|S|`` policies are too many to
tabulate); ``bob="history"``
over every history-dependent strategy of Bob, by the sequence form
(:mod:`goeformal.game.sequence`): the true optimum against which ADE is benchmarked.
"""

from __future__ import annotations

from typing import Literal

from goeformal._validation import check_choice, check_type
from goeformal.errors import InvalidArgument
from goeformal.game.double_oracle import DoubleOracleEquilibrium, solve_double_oracle
from goeformal.game.lp import (
    DEFAULT_MAX_ENTRIES,
    DEFAULT_TOL,
    Equilibrium,
    LPSolver,
    _check_solver,
    _check_tables,
    solve_compact,
    solve_explicit,
)
from goeformal.game.model import GameTables, TimingGame, game_tables
from goeformal.game.sequence import (
    DEFAULT_MAX_SEQUENCES,
    BobTree,
    HistoryEquilibrium,
    solve_sequence_form,
)

__all__ = ["BOB_CLASSES", "solve_equilibrium"]

#: Bob's strategy classes: mixtures of stationary ``σ``, or every history-dependent one.
BOB_CLASSES: tuple[str, ...] = ("stationary", "history")


def solve_equilibrium(
    game: TimingGame,
    *,
    bob: Literal["stationary", "history"] = "stationary",
    method: Literal["compact", "explicit", "double-oracle", "sequence-form"] | None = None,
    solver: LPSolver = "HIGHS",
    tol: float = DEFAULT_TOL,
    max_entries: int = DEFAULT_MAX_ENTRIES,
    max_sequences: int = DEFAULT_MAX_SEQUENCES,
    tables: GameTables | None = None,
    tree: BobTree | None = None,
) -> Equilibrium | DoubleOracleEquilibrium | HistoryEquilibrium:
    """Certified equilibrium of the finite timing game (Theorem 1).

    Parameters
    ----------
    game : TimingGame
    bob : {"stationary", "history"}
        Bob's strategy class: mixtures of stationary ``σ`` (the game of Theorem 1), or
        every history-dependent strategy (perfect recall; the true optimum).
    method : {"compact", "explicit", "double-oracle"} for ``bob="stationary"`` (default
        ``"compact"``);
        ``"sequence-form"`` (the default and only method) for ``bob="history"``.
        ``"explicit"``: Dantzig's LP on the full payoff matrix (refused above
        ``max_entries``); ``"compact"``: the epigraph LP of ``proofs/compact_lp.md``;
        ``"double-oracle"``: the compact LP over a working set grown by an exact MILP best
        response (``proofs/double_oracle.md``; no tables of all policies, so ``tables`` is
        not accepted).
    solver : {"HIGHS", "CLARABEL"}
        LP solver of the stationary methods (the sequence form uses HiGHS).
    tol : float
        Certificate tolerance.
    max_entries, max_sequences : int
        Size guards of the explicit matrix and of Bob's tree.
    tables : GameTables, optional
        Precomputed :func:`~goeformal.game.game_tables` (all policies; stationary).
    tree : BobTree, optional
        Precomputed :func:`~goeformal.game.bob_tree` (history).

    Examples
    --------
    >>> from goeformal.chains import MarkovSource
    >>> g = TimingGame(MarkovSource([[0.9, 0.1], [0.2, 0.8]]), horizon=3, D=0, beta=0.5,
    ...                epsilon=1.0, t_max=2)
    >>> a = solve_equilibrium(g, method="explicit")
    >>> b = solve_equilibrium(g, method="compact")
    >>> h = solve_equilibrium(g, bob="history")
    >>> abs(a.value - b.value) < 1e-7, a.success, b.success, h.success
    (True, True, True, True)
    >>> h.value >= b.value - 1e-9              # history-dependent Bob is never worse off
    True
    """
    check_choice(bob, "bob", BOB_CLASSES)
    check_type(game, "game", TimingGame)
    if bob == "history":
        if method not in (None, "sequence-form"):
            raise InvalidArgument(
                "method", f"method must be 'sequence-form' for bob='history', got {method!r}"
            )
        return solve_sequence_form(game, tol=tol, max_sequences=max_sequences, tree=tree)
    method = "compact" if method is None else method
    check_choice(method, "method", ("compact", "explicit", "double-oracle"))
    _check_solver(solver)
    if method == "double-oracle":
        if tables is not None:
            raise InvalidArgument(
                "tables", "method='double-oracle' builds no tables of all policies; "
                "pass tables=None")
        if solver != "HIGHS":
            raise InvalidArgument("solver", f"solver must be 'HIGHS' for method='double-oracle' "
                                  f"(its master LP and MILP run on HiGHS), got {solver!r}")
        return solve_double_oracle(game, tol=tol)
    tab = game_tables(game) if tables is None else _check_tables(tables)
    if tab.game is not game:
        raise InvalidArgument("tables", "tables were computed for a different game")
    if method == "explicit":
        return solve_explicit(tab, solver=solver, tol=tol, max_entries=max_entries)
    return solve_compact(tab, solver=solver, tol=tol)
