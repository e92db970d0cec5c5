#!/usr/bin/env python
"""`goeformal reproduce` of an older commit against this tree, quick and full, in one run.

Usage (from the repository root)::

    python benchmarks/reproduce_speed.py --old 5078931 --out docs   # measure, merge into
                                           # benchmarks/report.json, re-render performance.md
    python benchmarks/run.py --reproduce-vs 5078931 --out docs      # the same, through run.py

The old commit is checked out into a temporary ``git worktree`` (removed afterwards) and
run with ``PYTHONPATH`` pointing at it; this tree runs with ``PYTHONPATH`` pointing here.
Each run is ``python -m goeformal.cli reproduce [--quick] --out DIR --jobs J --json`` in a
fresh subprocess, one after the other (never two at once): old quick, new quick, old full,
new full. The CSV tables of old and new are compared byte by byte. A cProfile of this
tree's quick and full runs (in a subprocess) says where the time goes. The result is
stored under ``"reproduce_speed"`` in the JSON report; ``render.py`` turns it into the
section "Reproduction: old main against this tree" of ``performance.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
REPORT = ROOT / "benchmarks" / "report.json"

#: Functions whose cumulative share of the profiled time the section quotes.
PROFILE_KEYS = {
    "run_episodes": "the sweeps (Figs. 4-7)",
    "save_figure": "writing the figures (PNG + PDF)",
    "figure2_table": "Fig. 2's table",
    "figure3_table": "Fig. 3's episode",
    "window_readouts": "batched readouts of Eve's leakage",
    "_walk_ahead": "ADE's predictions, walked ahead",
    "observe": "EveTracker.observe",
}

_PROFILE_SNIPPET = """
import cProfile, json, pstats, sys
NAMES = set(sys.argv[3].split(","))
from goeformal.studies import reproduce
prof = cProfile.Profile()
prof.enable()
reproduce(sys.argv[1], quick=sys.argv[2] == "quick", jobs=1)
prof.disable()
st = pstats.Stats(prof)
total = max(v[3] for v in st.stats.values())
out = {}
for (path, line, name), (_cc, _nc, _tt, ct, _callers) in st.stats.items():
    if "goeformal" in path and name in NAMES:
        out[name] = max(out.get(name, 0.0), ct / total)
print(json.dumps({"total_s": total, "shares": out}))
"""


def _run(pythonpath: Path, out: Path, quick: bool, jobs: int) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "goeformal.cli", "reproduce", "--out", str(out),
           "--jobs", str(jobs), "--json"] + (["--quick"] if quick else [])
    env = {**os.environ, "PYTHONPATH": str(pythonpath)}
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tempfile.gettempdir())
    wall = time.perf_counter() - t0
    summary = json.loads(proc.stdout) if proc.returncode == 0 and proc.stdout.strip() else {}
    return {"wall_s": wall, "returncode": proc.returncode,
            "internal_wall_s": summary.get("wall_time_s"),
            "stderr_tail": proc.stderr.strip().splitlines()[-1:] if proc.returncode else []}


def _profile(out: Path, quick: bool) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-c", _PROFILE_SNIPPET, str(out), "quick" if quick else "full",
           ",".join(PROFILE_KEYS)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True,
                          cwd=tempfile.gettempdir())
    return json.loads(proc.stdout.strip().splitlines()[-1]) if proc.returncode == 0 else {}


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()


def measure_old_new(old: str, *, jobs: int = 1, full: bool = True, profile: bool = True) -> dict:
    """Time old against new (quick, then full), compare their tables, profile the new."""
    res: dict[str, Any] = {
        "old_commit": _git("rev-parse", "--short", old),
        "new_commit": _git("rev-parse", "--short", "HEAD"),
        "new_dirty": bool(_git("status", "--porcelain", "--", "goeformal")),
        "jobs": jobs,
        "measured_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()),
        "modes": {},
    }
    with tempfile.TemporaryDirectory() as tmp:
        wt = Path(tmp) / "old"
        subprocess.run(["git", "worktree", "add", "--detach", str(wt), old], cwd=ROOT,
                       check=True, capture_output=True)
        try:
            for mode in ("quick", "full") if full else ("quick",):
                quick = mode == "quick"
                row: dict[str, Any] = {}
                for label, path in (("old", wt), ("new", ROOT)):
                    out = Path(tmp) / f"{label}_{mode}"
                    row[label] = _run(path, out, quick, jobs)
                    print(f"  {label} {mode}: {row[label]['wall_s']:.1f} s "
                          f"(rc {row[label]['returncode']})", flush=True)
                a, b = Path(tmp) / f"old_{mode}", Path(tmp) / f"new_{mode}"
                csvs = sorted(p.name for p in a.glob("*.csv"))
                row["csv_files"] = csvs
                row["identical"] = {f: (b / f).is_file()
                                    and (a / f).read_bytes() == (b / f).read_bytes()
                                    for f in csvs}
                row["speedup"] = row["old"]["wall_s"] / row["new"]["wall_s"]
                res["modes"][mode] = row
            res["load_average"] = os.getloadavg()[0]
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(wt)], cwd=ROOT,
                           capture_output=True)
        if profile:
            res["profile"] = {m: _profile(Path(tmp) / f"prof_{m}", m == "quick")
                              for m in (("quick", "full") if full else ("quick",))}
    res["agree"] = all(all(r["identical"].values()) and r["old"]["returncode"] == 0
                       == r["new"]["returncode"] for r in res["modes"].values())
    return res


def section(res: dict[str, Any]) -> list[str]:
    """The performance.md section for a ``measure`` result."""
    dirty = " + uncommitted changes" if res["new_dirty"] else ""
    L = ["## 5. Reproduction: old main against this tree", "",
         f"`goeformal reproduce [--quick] --out DIR --jobs {res['jobs']} --json`, each in a "
         "fresh subprocess, one after the other, of commit "
         f"{res['old_commit']} (a temporary `git worktree`, `PYTHONPATH` pointing at it) and "
         f"of this tree ({res['new_commit']}{dirty}), "
         f"measured {res['measured_utc']} UTC by `benchmarks/reproduce_speed.py` "
         f"(load average {res.get('load_average', float('nan')):.1f} at the end):", "",
         "| mode | old wall time | new wall time | old / new | inside the command, old / new "
         "| CSV tables |", "| --- | ---: | ---: | ---: | ---: | --- |"]
    for mode, r in res["modes"].items():
        same = r["identical"]
        verdict = ("all byte-identical" if same and all(same.values())
                   else "DIFFERENT: " + ", ".join(f for f, ok in same.items() if not ok))
        o, n = r["old"], r["new"]
        inside = (f"{o['internal_wall_s']:.1f} s / {n['internal_wall_s']:.1f} s"
                  if o["internal_wall_s"] and n["internal_wall_s"] else "")
        L.append(f"| {mode} | {o['wall_s']:.1f} s | {n['wall_s']:.1f} s | "
                 f"**{r['speedup']:.1f}×** | {inside} | {verdict} ({len(same)} files) |")
    prof = res.get("profile") or {}
    if prof:
        L += ["", "Where this tree's time goes (cProfile of `reproduce(out, quick=..., jobs=1)` "
              "in a subprocess, cumulative shares of the profiled time, which cProfile "
              "inflates for Python-heavy code):", "",
              "| function | " + " | ".join(prof) + " |",
              "| --- | " + " | ".join("---:" for _ in prof) + " |"]
        for key, label in PROFILE_KEYS.items():
            if not any(key in p.get("shares", {}) for p in prof.values()):
                continue  # not measured by this report's profile
            cells = [f"{100 * p.get('shares', {}).get(key, 0.0):.0f} %" for p in prof.values()]
            L.append(f"| `{key}` ({label}) | " + " | ".join(cells) + " |")
        L.append("| profiled total | " + " | ".join(
            f"{p.get('total_s', 0.0):.1f} s" for p in prof.values()) + " |")
    L += ["", "What made it faster, with the same numbers (each change keeps the operations "
          "and operands of the old code, so the floats are equal bit for bit; "
          "`tests/test_experiments.py::test_batched_readout_equals_the_step_by_step_loop` and "
          "`tests/test_countermeasures.py::test_batched_predictions_equal_the_step_by_step_walk` "
          "and `::test_walk_ahead_changes_no_number` check it): a fixed policy's trace is read out "
          "2048 steps at a time (`EveTracker.window_readouts`, the per-step smoothing batched "
          "with `matmul`, whose result for each matrix of a stack does not depend on the "
          "stack) and shared by the episodes of a configuration with the same pulls (all PP "
          "episodes); ADE computes only the prediction Alg. 1 reads in its mode, walks it up "
          "to eight intervals ahead on the assumption that ADE keeps its mode (the public "
          "history is then known: PP's period, or σ of the episode's states) and reads the "
          "walk out in one batch, and Eve's readout of the interval ADE then chose reuses "
          "those numbers (the naive Eve's model is the prediction's); a closed epoch's "
          "smoothing factors are computed once; the sweep's tasks are configurations, not "
          "episodes. The quick run gains less because drawing the six figures (PNG and PDF) "
          "and Fig. 2's 80 schedules, which no sweep setting changes, are about two thirds "
          "of it."]
    return L


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", default="5078931", help="the older commit (default: 5078931)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--no-full", action="store_true", help="quick mode only")
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--json", type=Path, default=REPORT,
                    help="JSON report to merge the result into (key 'reproduce_speed')")
    ap.add_argument("--out", type=Path, default=None, help="re-render OUT/performance.md")
    args = ap.parse_args(argv)
    res = measure_old_new(args.old, jobs=args.jobs, full=not args.no_full,
                  profile=not args.no_profile)
    rep = json.loads(args.json.read_text()) if args.json.is_file() else {}
    rep["reproduce_speed"] = res
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import measure

    measure.write_report(rep, args.json)
    print("\n".join(section(res)))
    if args.out is not None:
        import render

        render.render(rep, args.out)
    return 0 if res["agree"] else 1


if __name__ == "__main__":
    sys.exit(main())
