"""ADE's two prediction rules at the Fig. 3 point (docs/reproduction.md, "ADE's prediction
rule"): the Fig. 3 episode under each rule and Eve model, and how often ADE switches, and
why (goeformal.studies.forensics.ade_switch_study).

Run: python docs/scripts/ade_rules.py > docs/data/ade_rules.json   (about a minute)
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from goeformal.studies.episodes import Config, Setting, simulate_config
from goeformal.studies.forensics import ade_switch_study


def fig3_episode(st: Setting) -> dict:
    """The Fig. 3 episode (seed [0, 3], as figure3_table) of PP, MPI and ADE."""
    out = {}
    for kind in ("pp", "mpi", "ade"):
        res = simulate_config(Config(st, policy=kind, n_steps=200), np.random.default_rng([0, 3]))
        s = res.summary(st.l_max)
        out[kind] = {k: s[k] for k in ("mean_leakage", "mean_reward", "eve_accuracy",
                                       "above_lmax_fraction", "periodic_fraction",
                                       "switches_to_periodic", "switches_to_goal")}
        inside = (res.leakage >= st.l_min) & (res.leakage <= st.l_max)
        out[kind]["inside_band_fraction"] = float(inside.mean())
    return out


def main() -> None:
    base = Setting()
    data = {"fig3": {f"{r}/{e}": fig3_episode(replace(base, prediction=r, eve=e))
                     for r in ("interval", "pull") for e in ("naive", "aware")},
            "switches_fig7_d5": ade_switch_study(base)}
    print(json.dumps(data, indent=1))


if __name__ == "__main__":
    main()
