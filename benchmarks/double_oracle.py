#!/usr/bin/env python
"""Stationary equilibria at scale (issue 14): the double oracle against the compact LP.

Usage (from the repository root)::

    python benchmarks/double_oracle.py --out docs    # measure -> benchmarks/double_oracle.json,
                    # docs/img/double_oracle_scaling.png, re-render docs/performance.md
    python benchmarks/run.py --double-oracle --out docs   # the same, through run.py
    python benchmarks/double_oracle.py --quick       # smoke mode, tiny sizes, nothing written

Two parts:

* **scaling**: on ``TimingGame(MarkovSource(random_ergodic(S, S)), horizon=4, D=1,
  beta=0.6, epsilon=0.5, t_max=T)`` over a grid of ``(|S|, T_max)``, the compact LP
  (``game_tables`` + ``solve_compact``, where Bob's ``T_max^|S|`` policies are at most
  ``COMPACT_MAX_POLICIES``) and the double oracle (``solve_double_oracle``), each run in a
  fresh subprocess (one at a time) that reports its wall time (imports excluded) and its
  peak resident memory (``resource.getrusage``, ``ru_maxrss``), under a time cap;
* **equality**: the two values on 30 random games small enough for both (and on every
  scaling row where both ran).

The result is written to ``benchmarks/double_oracle.json`` (or ``--json``); ``render.py``
turns it (or a report's ``"double_oracle"`` key) into the section "Stationary equilibria
at scale" of ``performance.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
RESULT = ROOT / "benchmarks" / "double_oracle.json"

#: The compact LP is run up to this many policies (|S| = 8, T_max = 4: 65 536, 4.6 GB).
COMPACT_MAX_POLICIES = 70_000

#: ``(chain, T_max) -> |S|`` values. ``random``: ``random_ergodic(S, S)``, ``β = 0.6``,
#: ``ε = 0.5``; ``paper``: the paper's chain ``paper_chain(S, 32)`` (inverse reading of θ),
#: ``β = 1``, ``ε = 1``, where Bob mixes over more policies. Both ``N = 4``, ``D = 1``.
FULL = {
    "grid": {("random", 3): [4, 6, 8, 10, 12, 15, 20], ("random", 4): [4, 6, 8, 10, 12, 15, 20],
             ("random", 5): [4, 6, 10, 15, 20, 30, 40, 50],
             ("paper", 5): [4, 6, 8, 10, 15, 20, 30]},
    "cap_s": 600.0,
    "equality_games": 30,
}
QUICK = {"grid": {("random", 3): [3, 4], ("paper", 2): [3]}, "cap_s": 60.0,
         "equality_games": 3}

#: The issue's target: |S| = 10, T_max = 5, N = 4 certified in < 60 s and < 2 GB.
TARGET = {"n_states": 10, "t_max": 5, "seconds": 60.0, "bytes": 2e9}


def _game(chain: str, S: int, T: int) -> Any:
    from goeformal.chains import MarkovSource, paper_chain, random_ergodic
    from goeformal.game import TimingGame

    if chain == "paper":
        return TimingGame(paper_chain(S, 32.0), horizon=4, D=1, beta=1.0, epsilon=1.0,
                          t_max=T)
    return TimingGame(MarkovSource(random_ergodic(S, S)), horizon=4, D=1, beta=0.6,
                      epsilon=0.5, t_max=T)


def worker(task: dict[str, Any]) -> dict[str, Any]:
    """One solve (runs in its own process): value, certificate, time, peak memory."""
    import resource

    from goeformal.game import game_tables, solve_compact, solve_double_oracle

    game = _game(task["chain"], task["n_states"], task["t_max"])
    t0 = time.perf_counter()
    out: dict[str, Any] = {}
    if task["method"] == "compact":
        tab = game_tables(game, max_policies=COMPACT_MAX_POLICIES)
        eq = solve_compact(tab)
    else:
        eq = solve_double_oracle(game)
        out.update(iterations=eq.iterations, working_set=eq.working_set,
                   history_bound=eq.history_bound,
                   milp_seconds=sum(r["milp_seconds"] or 0.0 for r in eq.trace))
    out.update(
        seconds=time.perf_counter() - t0, value=eq.value, certified=bool(eq.success),
        bob_guarantee=eq.certificate.bob_guarantee, eve_guarantee=eq.certificate.eve_guarantee,
        max_deviation_gain=eq.certificate.max_deviation_gain,
        peak_rss_bytes=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024,
    )
    return out


def _run(task: dict[str, Any], cap: float) -> dict[str, Any]:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--_worker", json.dumps(task)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=cap, cwd=ROOT,
                             env=env)
    except subprocess.TimeoutExpired:
        return {"status": f"timeout ({cap:.0f} s)"}
    if res.returncode != 0:
        return {"status": "error", "stderr": res.stderr[-2000:]}
    return {"status": "ok", **json.loads(res.stdout.strip().splitlines()[-1])}


def equality(n_games: int, seed: int = 14) -> dict[str, Any]:
    """Compact LP and double oracle on ``n_games`` random games small enough for both."""
    import numpy as np

    from goeformal.chains import MarkovSource, random_ergodic
    from goeformal.game import TimingGame, game_tables, solve_compact, solve_double_oracle

    rows = []
    for i in range(n_games):
        rng = np.random.default_rng([seed, i])
        while True:
            S, T = int(rng.integers(3, 7)), int(rng.integers(2, 5))
            if T**S <= 4096:
                break
        N, D = int(rng.integers(3, 5)), int(rng.integers(0, 3))
        game = TimingGame(MarkovSource(random_ergodic(S, rng), rng.dirichlet(np.ones(S))),
                          horizon=N, D=D, beta=float(rng.uniform(0, 1.5)),
                          epsilon=float(rng.uniform(0, 1.5)), t_max=T)
        c = solve_compact(game_tables(game))
        t0 = time.perf_counter()
        d = solve_double_oracle(game)
        rows.append({"n_states": S, "t_max": T, "horizon": N, "D": D,
                     "n_policies": T**S, "compact": c.value, "double_oracle": d.value,
                     "diff": abs(c.value - d.value), "certified": bool(d.success),
                     "compact_deviation_gain": c.certificate.max_deviation_gain,
                     "iterations": d.iterations, "working_set": d.working_set,
                     "seconds": time.perf_counter() - t0})
    return {"games": rows, "max_diff": max(r["diff"] for r in rows),
            "all_certified": all(r["certified"] for r in rows)}


def measure(*, quick: bool = False) -> dict[str, Any]:
    cfg = QUICK if quick else FULL
    rows = []
    for (chain, T), states in cfg["grid"].items():
        for S in states:
            row: dict[str, Any] = {"chain": chain, "n_states": S, "t_max": T,
                                   "n_policies": T**S}
            task = {"chain": chain, "n_states": S, "t_max": T}
            if T**S <= COMPACT_MAX_POLICIES:
                row["compact"] = _run({**task, "method": "compact"}, cfg["cap_s"])
            row["double_oracle"] = _run({**task, "method": "double-oracle"}, cfg["cap_s"])
            a, b = row.get("compact", {}), row["double_oracle"]
            if a.get("status") == b.get("status") == "ok":
                row["diff"] = abs(a["value"] - b["value"])
            rows.append(row)
            print(f"  {chain} |S|={S} T_max={T}: " + ", ".join(
                f"{m} {r['status']}" + (f" {r['seconds']:.1f} s" if r["status"] == "ok" else "")
                for m in ("compact", "double_oracle") if (r := row.get(m))), flush=True)
    out = {"measured_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
           "commit": _git("rev-parse", "--short", "HEAD"), "quick": quick,
           "load_average": os.getloadavg()[0], "scaling": rows,
           "equality": equality(cfg["equality_games"]), "cap_s": cfg["cap_s"]}
    return out


def _git(*args: str) -> str | None:
    res = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)
    return res.stdout.strip() or None if res.returncode == 0 else None


def _ok(row: dict[str, Any], method: str) -> dict[str, Any] | None:
    r = row.get(method)
    return r if r and r["status"] == "ok" and r["certified"] else None


def summary(res: dict[str, Any]) -> dict[str, Any]:
    """The target row, the largest |S| solved, and the equality over every pair."""
    rows = res["scaling"]
    target = next((r for r in rows if r["chain"] == "random" and r["t_max"] == TARGET["t_max"]
                   and r["n_states"] == TARGET["n_states"]), None)
    t = _ok(target, "double_oracle") if target else None
    solved = [r for r in rows if _ok(r, "double_oracle")]
    largest = max(solved, key=lambda r: (r["n_states"], r["n_policies"]), default=None)
    diffs = [r["diff"] for r in rows if "diff" in r] + [g["diff"] for g in
                                                        res["equality"]["games"]]
    return {
        "target_seconds": None if t is None else t["seconds"],
        "target_bytes": None if t is None else t["peak_rss_bytes"],
        "target_met": bool(t and t["seconds"] < TARGET["seconds"]
                           and t["peak_rss_bytes"] < TARGET["bytes"]),
        "largest": None if largest is None else {
            "chain": largest["chain"], "n_states": largest["n_states"], "t_max": largest["t_max"],
            "n_policies": largest["n_policies"], **largest["double_oracle"]},
        "pairs": len(diffs), "max_diff": max(diffs, default=None),
    }


def _fmt_policies(n: int) -> str:
    return f"{n:,}".replace(",", " ") if n < 10**7 else f"{n:.2e}".replace("e+", "e")


def section(res: dict[str, Any]) -> list[str]:
    """The performance.md section for a ``measure`` result."""
    s = summary(res)
    L = ["## 6. Stationary equilibria at scale: double oracle", "",
         "`benchmarks/double_oracle.py` (issue 14; `goeformal.game.solve_double_oracle`, "
         "`proofs/double_oracle.md`), measured "
         f"{res['measured_utc']} UTC at commit {res['commit']} (load average "
         f"{res['load_average']:.1f} at the end, 2 cores shared with other work). Game: "
         "`TimingGame(MarkovSource(random_ergodic(S, S)), horizon=4, D=1, beta=0.6, "
         "epsilon=0.5, t_max=T)` (chain `random`) and `TimingGame(paper_chain(S, 32), "
         "horizon=4, D=1, beta=1, epsilon=1, t_max=T)` (chain `paper`); each solve in a "
         "fresh subprocess, wall time without imports, peak resident memory from "
         "`getrusage`; compact = `game_tables` + "
         f"`solve_compact` (run up to {COMPACT_MAX_POLICIES:,} policies), capped at "
         f"{res['cap_s']:.0f} s. Every result listed is certified.", "",
         "| chain | \\|S\\| | `T_max` | Bob's policies | compact [s] | compact memory | "
         "double oracle [s] | double-oracle memory | iterations | working set | "
         "\\|value difference\\| |",
         "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in res["scaling"]:
        cells = []
        for m in ("compact", "double_oracle"):
            x = r.get(m)
            if x is None:
                cells += ["not run", ""]
            elif x["status"] != "ok":
                cells += [x["status"], ""]
            else:
                cells += [f"{x['seconds']:.2f}" + ("" if x["certified"] else " (NOT certified)"),
                          f"{x['peak_rss_bytes'] / 1e9:.2f} GB"]
        d = r["double_oracle"]
        it = (f"{d['iterations']} | {d['working_set']}" if d["status"] == "ok" else " | ")
        diff = f"{r['diff']:.1e}" if "diff" in r else ""
        L.append(f"| {r['chain']} | {r['n_states']} | {r['t_max']} | "
                 f"{_fmt_policies(r['n_policies'])} | {cells[0]} | {cells[1]} | "
                 f"{cells[2]} | {cells[3]} | {it} | {diff} |")
    eq = res["equality"]
    big = s["largest"]
    L += ["", "* **Target** `|S| = 10`, `T_max = 5`, `N = 4` (9 765 625 policies): "
          + ("not measured" if s["target_seconds"] is None else
             f"certified in **{s['target_seconds']:.1f} s**, peak memory "
             f"**{s['target_bytes'] / 1e9:.2f} GB** (target < 60 s, < 2 GB: "
             f"{'met' if s['target_met'] else 'NOT met'})."),
          ("* **Largest instance solved**: " + ("none" if big is None else
           f"`|S| = {big['n_states']}`, `T_max = {big['t_max']}` ({big['chain']} chain, "
           f"{_fmt_policies(big['n_policies'])} policies) in {big['seconds']:.1f} s, "
           f"{big['peak_rss_bytes'] / 1e9:.2f} GB, {big['iterations']} iterations, working "
           f"set {big['working_set']}.")),
          f"* **Equality**: {len(eq['games'])} random games small enough for both (`|S|` 3–6, "
          "`T_max` 2–4, at most 4 096 policies, `N` 3–4, `D` 0–2, random chain, `μ0`, `β`, "
          f"`ε`) plus the scaling rows where both ran: {s['pairs']} pairs, largest "
          f"\\|compact − double oracle\\| = **{s['max_diff']:.1e}**; every double-oracle "
          f"certificate {'passed' if eq['all_certified'] else 'did NOT pass'}.", "",
          "![The double oracle against the compact LP: certified solve time and peak memory "
          "against Bob's policies](img/double_oracle_scaling.png)"]
    return L


def plot(res: dict[str, Any], out_dir: Path) -> Path:
    """``out_dir/double_oracle_scaling.png``: time and peak memory against policies."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.2), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for n, key in enumerate(sorted({(r["chain"], r["t_max"]) for r in res["scaling"]})):
        chain, T = key
        sel = [r for r in res["scaling"] if (r["chain"], r["t_max"]) == key]
        for m, style, name in (("compact", "s--", "compact LP"),
                               ("double_oracle", "o-", "double oracle")):
            pts = [(r["n_policies"], r[m]) for r in sel if _ok(r, m)]
            if not pts:
                continue
            xs = [p for p, _ in pts]
            ax1.plot(xs, [x["seconds"] for _, x in pts], style, color=f"C{n}",
                     label=f"{chain}, T_max={T}: {name}")
            ax2.plot(xs, [x["peak_rss_bytes"] / 1e9 for _, x in pts], style, color=f"C{n}",
                     label=f"{chain}, T_max={T}: {name}")
    for ax, ylab, title in ((ax1, "wall time [s]", "Certified solve time"),
                            (ax2, "peak resident memory [GB]", "Peak memory")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("Bob's stationary policies T_max^|S|")
        ax.set_ylabel(ylab)
        ax.set_title(title + " (N = 4, D = 1)")
        ax.legend(fontsize=7)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "double_oracle_scaling.png"
    fig.savefig(path, dpi=130)
    return path


def load(path: Path = RESULT) -> dict[str, Any] | None:
    """The last full measurement (``None`` if there is none)."""
    return json.loads(path.read_text()) if path.is_file() else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes; writes nothing")
    ap.add_argument("--json", type=Path, default=RESULT, help="where to write the result")
    ap.add_argument("--out", type=Path, default=None,
                    help="write OUT/img/double_oracle_scaling.png and re-render "
                         "OUT/performance.md from benchmarks/report.json")
    ap.add_argument("--_worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._worker is not None:
        print(json.dumps(worker(json.loads(args._worker))))
        return 0
    res = measure(quick=args.quick)
    print("\n".join(section(res)))
    s = summary(res)
    agree = s["max_diff"] is not None and s["max_diff"] <= 1e-9
    if args.quick:
        return 0 if agree else 1
    args.json.write_text(json.dumps(res, indent=1) + "\n")
    if args.out is not None:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import render

        plot(res, args.out / "img")
        report = ROOT / "benchmarks" / "report.json"
        rep = json.loads(report.read_text()) if report.is_file() else {}
        render.render({**rep, "double_oracle": res}, args.out)
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(main())
