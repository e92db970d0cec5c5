#!/usr/bin/env python
"""Benchmarks of goeformal against peer libraries (issue 7): measure, then render.

The work is split in two modules next to this one: ``measure.py`` runs the measurements
and writes the JSON report (``benchmarks/report.json``), ``render.py`` reads a report and
writes ``performance.md`` and the plots. This entry point runs both. Usage (from the
repository root)::

    python benchmarks/run.py --out docs            # full run: report, docs/performance.md,
                                                   # docs/img/perf_*.png
    python benchmarks/run.py --only mpi --out docs # re-measure item 2, merged into the report
    python benchmarks/run.py --quick               # smoke mode, tiny sizes, no end-to-end run
    python benchmarks/run.py --render benchmarks/report.json --out docs   # render only

The JSON report goes to ``--json`` (default ``benchmarks/report.json``, or the git-ignored
``benchmarks/results/report_quick.json`` with ``--quick``). The exit status is 1 if any answer
check failed (timings never fail the run).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

# the sibling modules, also when this file is loaded by path (tests/test_benchmarks_smoke.py)
sys.path.insert(0, str(Path(__file__).resolve().parent))
import measure
import render

# What callers of this entry point read from it (the smoke test checks the answers with them).
GAME_METHODS = measure.GAME_METHODS
LEAKAGE_ATOL = measure.LEAKAGE_ATOL
PEERS_1 = measure.PEERS_1
PEERS_2 = measure.PEERS_2
POSTERIOR_ATOL = measure.POSTERIOR_ATOL
VALUE_ATOL = measure.VALUE_ATOL
mdp_arrays = measure.mdp_arrays


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    measure.add_measure_arguments(ap)
    ap.add_argument("--out", type=Path, default=None,
                    help="write OUT/performance.md and OUT/img/perf_*.png (e.g. docs)")
    ap.add_argument("--render", type=Path, default=None, metavar="REPORT",
                    help="only re-render --out from an existing JSON report")
    ap.add_argument("--reproduce-vs", default=None, metavar="COMMIT",
                    help="only time `reproduce` (quick and full) of COMMIT against this tree "
                         "(benchmarks/reproduce_speed.py), merged into the report")
    ap.add_argument("--double-oracle", action="store_true",
                    help="only run the double oracle's scaling benchmark "
                         "(benchmarks/double_oracle.py), merged into the report")
    args = ap.parse_args(argv)
    if args.double_oracle:
        import double_oracle

        return double_oracle.main((["--quick"] if args.quick else [])
                                  + (["--out", str(args.out)] if args.out else []))
    if args.reproduce_vs is not None:
        import reproduce_speed

        return reproduce_speed.main(["--old", args.reproduce_vs]
                                    + (["--out", str(args.out)] if args.out else []))
    if args._game_worker:
        measure.game_worker()
        return 0
    if args.render is not None:
        if args.out is None:
            ap.error("--render needs --out")
        render.render(json.loads(args.render.read_text()), args.out)
        return 0
    rep, path = measure.run_measure(args)
    if args.out is not None:
        render.render(rep, args.out)
    return measure.summarise(rep, path)


if __name__ == "__main__":
    sys.exit(main())
