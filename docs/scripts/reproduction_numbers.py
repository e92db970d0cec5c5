"""Numbers of docs/reproduction.md that the `reproduce` command does not print.

Run: python docs/scripts/reproduction_numbers.py > docs/data/reproduction_numbers.json
(about a minute on 2 cores). Seeds are fixed; every figure is re-computed, none fitted.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from goeformal.studies.episodes import Config, Setting, figure2_table, run_episodes


def fig7_point(st: Setting, n_ep: int = 10, n_steps: int = 200, seed: int = 0) -> dict:
    cfgs = [Config(st, policy=k, n_steps=n_steps) for k in ("pp", "mpi", "ade")]
    res = run_episodes(cfgs, n_ep, seed, jobs=2)
    out = {}
    for cfg, eps in zip(cfgs, res, strict=True):
        out[cfg.policy] = {
            k: [float(np.mean([e[k] for e in eps])), float(np.std([e[k] for e in eps]))]
            for k in ("mean_leakage", "mean_reward", "bob_accuracy", "eve_accuracy",
                      "above_lmax_fraction", "periodic_fraction")
        }
    return out


def exact_grid(reading: str, gamma: float) -> dict:
    rows = figure2_table(base=Setting(theta_reading=reading, gamma=gamma))  # type: ignore[arg-type]
    gain = [r["mpi_average_reward"] / r["pp_average_reward"] - 1 for r in rows
            if r["pp_average_reward"] > 0]
    at = next(r for r in rows if r["theta"] == 32.0 and r["beta"] == 1.0)
    return {
        "mean_relative_reward_gain_mpi_vs_pp": float(np.mean(gain)),
        "max_entropy_tau": float(max(r["entropy_tau"] for r in rows)),
        "mean_entropy_tau": float(np.mean([r["entropy_tau"] for r in rows])),
        "theta32_beta1": {k: at[k] for k in ("mpi_average_reward", "pp_average_reward",
                                             "pp_period", "entropy_tau", "transmission_rate")},
        "mpi_below_pp_average": [(r["theta"], r["beta"]) for r in rows
                                 if r["mpi_average_reward"] < r["pp_average_reward"] - 1e-12],
    }


def main() -> None:
    base = Setting()
    out = {
        "exact_grid": {f"{rd}_gamma{g}": exact_grid(rd, g)
                       for rd in ("inverse", "printed") for g in (0.9, 0.95, 0.99, 0.999)},
        "fig7_D5": {
            "inverse_naive_exact": fig7_point(base),
            "inverse_aware_exact": fig7_point(replace(base, eve="aware")),
            "inverse_naive_paper": fig7_point(replace(base, smoother="paper")),
            "printed_naive_exact": fig7_point(replace(base, theta_reading="printed")),
            "inverse_naive_exact_gamma0.9": fig7_point(replace(base, gamma=0.9)),
        },
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
