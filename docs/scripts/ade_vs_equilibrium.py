"""Can ADE (history-dependent) beat the equilibrium over stationary timing policies?

Run: python docs/scripts/ade_vs_equilibrium.py  (about a minute). Random tiny games, against
the value over stationary σ (`bob="stationary"`; against the history value no gap is < 0),
fixed seeds; prints a JSON summary used in docs/game.md.
"""

from __future__ import annotations

import json

import numpy as np

from goeformal.chains import MarkovSource, random_ergodic
from goeformal.countermeasures import ADE, ade_chooser
from goeformal.game import TimingGame
from goeformal.scheduling import SchedulingProblem, best_periodic, solve_mpi
from goeformal.studies.game import benchmark


def main(n_games: int = 60) -> None:
    rows = []
    for i in range(n_games):
        rng = np.random.default_rng([2026, i])
        S, T, N, D = 3, 3, 6, 1
        src = MarkovSource(random_ergodic(S, rng, density=0.5))
        beta = float(rng.choice([0.3, 0.6, 1.0]))
        eps = float(rng.choice([0.1, 0.5, 1.0, 2.0]))
        lo = float(rng.choice([0.0, 0.2, 0.4]))
        hi = lo + float(rng.choice([0.0, 0.2, 0.4]))
        eve = str(rng.choice(["naive", "aware"]))
        prob = SchedulingProblem(src, beta=beta, t_max=T)
        ade = ADE(solve_mpi(prob).policy, period=int(best_periodic(prob)[0].sigma[0]),
                  l_min=lo, l_max=hi, D=D, eve=eve)
        game = TimingGame(src, horizon=N, D=D, beta=beta, epsilon=eps, t_max=T)
        for payoff in ("accuracy", "entropy"):
            b = benchmark(game, chooser=ade_chooser(src, ade), payoff=payoff, bob="stationary")
            rows.append({"game": i, "payoff": payoff, "beta": beta, "epsilon": eps,
                         "l_min": lo, "l_max": hi, "eve": eve, "value": b["value"],
                         **{f"gap_{k}": v for k, v in b["gaps"].items()},
                         "certificate_passed": b["certificate"]["passed"]})
    out = {}
    for payoff in ("accuracy", "entropy"):
        r = [x for x in rows if x["payoff"] == payoff]
        neg = [x for x in r if x["gap_ade"] < -1e-9]
        out[payoff] = {
            "n_games": len(r),
            "all_certificates_passed": all(x["certificate_passed"] for x in r),
            "ade_beats_value": len(neg),
            "min_gap_ade": min(x["gap_ade"] for x in r),
            "mean_gap": {k: float(np.mean([x[f"gap_{k}"] for x in r]))
                         for k in ("mpi", "pp", "best_pure", "ade")},
            "ade_better_than_mpi": sum(x["gap_ade"] < x["gap_mpi"] - 1e-9 for x in r),
            "example_beating": neg[0] if neg else None,
        }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
