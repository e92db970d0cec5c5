#!/usr/bin/env python
"""The paper's game on the paper's chain (issue 17): HSVI's certified bounds on the
discounted infinite game (``D = 0``), with MPI, the best PP and ADE on the same scale.

Usage (from the repository root)::

    python benchmarks/hsvi.py                 # every point of POINTS, one subprocess each,
                                              # -> benchmarks/hsvi.json, docs/img/hsvi_bounds.png
    python benchmarks/hsvi.py --plot          # re-draw the figure from benchmarks/hsvi.json
    python benchmarks/hsvi.py --point 0.9 1.0 # one point, JSON on stdout
    python benchmarks/hsvi.py --ade-only      # re-measure only the ADE entries

Instance: ``paper_chain(30, 32)`` (the default inverse reading of θ), ``T_max = 10``,
``β = 1``; target gap 1 % of the payoff range ``(ρ_max - ρ_min)/(1 - γ)``; HSVI's time limit
``TIME_LIMIT`` per point. Each point runs in a fresh subprocess, one at a time, which
reports its wall time and its peak resident memory (``resource.getrusage``,
``ru_maxrss``).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULT = ROOT / "benchmarks" / "hsvi.json"
FIGURE_DIR = ROOT / "docs" / "img"

#: ``(γ, ε)`` points of the headline table.
POINTS = ((0.8, 0.25), (0.8, 1.0), (0.85, 0.25), (0.85, 1.0), (0.9, 0.25), (0.9, 1.0))

#: HSVI's time limit per point [s] (the issue's budget: under 10 minutes a point).
TIME_LIMIT = 540.0


def run_point(gamma: float, epsilon: float, time_limit: float) -> dict:
    from goeformal.chains import paper_chain
    from goeformal.studies.infinite import infinite_game

    t0 = time.perf_counter()
    out = infinite_game(paper_chain(30, 32), gamma=gamma, beta=1.0, epsilon=epsilon,
                        t_max=10, time_limit=time_limit, policy_time_limit=60.0)
    out["wall_seconds"] = time.perf_counter() - t0
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def rerun_ade(results: list[dict]) -> None:
    """Re-measure only the ADE entries of ``results`` in place (same episodes and seed;
    HSVI, MPI and PP untouched), with their wall time in ``ade["seconds"]``."""
    from goeformal.chains import paper_chain
    from goeformal.game import TimingPOSG
    from goeformal.scheduling import TimingPolicy
    from goeformal.studies.infinite import ade_guarantee

    source = paper_chain(30, 32)
    for r in results:
        g, a = r["game"], r["ade"]
        posg = TimingPOSG(source, gamma=g["gamma"], beta=g["beta"], epsilon=g["epsilon"],
                          t_max=g["t_max"])
        sigma = TimingPolicy(r["mpi"]["sigma"], t_max=g["t_max"])
        t0 = time.perf_counter()
        new = ade_guarantee(posg, sigma, period=a["period"], l_min=a["l_min"],
                            l_max=a["l_max"], episodes=a["episodes"], seed=0)
        r["ade"] = {**new, "seconds": time.perf_counter() - t0}
        print(f"γ={g['gamma']} ε={g['epsilon']}: ADE {new['estimate']:.4f} "
              f"± {2 * new['stderr']:.4f} (2 s.e.), {r['ade']['seconds']:.1f} s", flush=True)


def plot(results: list[dict]) -> Path:
    import numpy as np
    from matplotlib.figure import Figure

    from goeformal.studies.files import save_figure

    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot()
    for r in results:
        tr = r["trace"]
        sec = [max(row[0], 1e-2) for row in tr]
        label = f"γ={r['game']['gamma']}, ε={r['game']['epsilon']}"
        # the trace holds each trial's raw LP bounds; the certified ones are the best so far
        lower = np.maximum.accumulate([row[1] for row in tr])
        upper = np.minimum.accumulate([row[2] for row in tr])
        line, = ax.plot(sec, upper, drawstyle="steps-post", label=label)
        ax.plot(sec, lower, drawstyle="steps-post", color=line.get_color(), linestyle="--")
    ax.set_xscale("log")
    ax.set_xlabel("HSVI wall time [s]")
    ax.set_ylabel("Bob's discounted payoff: upper (solid), lower (dashed)")
    ax.set_title("HSVI on the paper's chain (|S| = 30, T_max = 10, β = 1, D = 0)")
    ax.legend(fontsize=8)
    return save_figure(fig, FIGURE_DIR, "hsvi_bounds")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--point", nargs=2, type=float, metavar=("GAMMA", "EPSILON"))
    ap.add_argument("--time-limit", type=float, default=TIME_LIMIT)
    ap.add_argument("--plot", action="store_true")
    ap.add_argument("--ade-only", action="store_true",
                    help="re-measure only the ADE entries of benchmarks/hsvi.json")
    args = ap.parse_args()
    if args.ade_only:
        results = json.loads(RESULT.read_text())
        rerun_ade(results)
        RESULT.write_text(json.dumps(results, indent=1))
        return
    if args.point:
        json.dump(run_point(*args.point, args.time_limit), sys.stdout)
        return
    if args.plot:
        print(plot(json.loads(RESULT.read_text())))
        return
    results = json.loads(RESULT.read_text()) if RESULT.exists() else []
    done = {(r["game"]["gamma"], r["game"]["epsilon"]) for r in results}
    for gamma, eps in POINTS:
        if (gamma, eps) in done:
            continue
        res = subprocess.run([sys.executable, __file__, "--point", str(gamma), str(eps),
                              "--time-limit", str(args.time_limit)],
                             capture_output=True, text=True, check=True)
        results.append(json.loads(res.stdout))
        RESULT.write_text(json.dumps(results, indent=1))
        r = results[-1]
        print(f"γ={gamma} ε={eps}: [{r['lower']:.4f}, {r['upper']:.4f}] gap {r['gap']:.4f} "
              f"({100 * r['relative_gap']:.2f} %), {r['seconds']:.0f} s, "
              f"{r['peak_rss_mb']:.0f} MB", flush=True)
    print(plot(results))


if __name__ == "__main__":
    main()
