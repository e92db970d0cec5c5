"""The readings grid of docs/reproduction.md ("Forensics"): every reading of the paper's open
choices, scored by its distance to the paper's numbers (goeformal.studies.forensics).

Run: python docs/scripts/forensics.py [--out docs/data/forensics.json] [--markdown]
(about ten minutes on this 2-core machine: 8 simulated (θ reading, γ, smoother) triples,
each with PP, MPI and four ADE variants on the 80-point grid and at the Fig. 7 point).
Seeds are fixed; nothing is fitted. ``--markdown`` prints the tables the page quotes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from goeformal.studies.forensics import CLAIMS, PAPER, forensics


def _pct(x: float) -> str:
    return f"{100 * x:+.0f} %"


def markdown(res: dict) -> str:
    rows = sorted(res["rows"], key=lambda r: r["scores"]["overall"])
    L = ["| rank | reading | Fig. 3 | Fig. 7 | grid | overall | claims reproduced |",
         "| ---: | --- | ---: | ---: | ---: | ---: | ---: |"]
    for i, r in enumerate(rows[:12], 1):
        s = r["scores"]
        L.append(f"| {i} | {r['label']} | {s['fig3']:.3f} | {s['fig7']:.3f} | {s['grid']:.3f} "
                 f"| **{s['overall']:.3f}** | {sum(r['claims'].values())}/{len(CLAIMS)} |")
    default = next(r for r in rows if r["label"] == "default")
    L += ["", f"default reading: rank {rows.index(default) + 1} of {len(rows)}, overall "
          f"{default['scores']['overall']:.3f}", ""]
    L += ["| claim | readings that reproduce it |", "| --- | --- |"]
    for c in res["claims"].values():
        n = len(c["readings"])
        shown = "; ".join(c["readings"][:4]) + (f"; … ({n} in all)" if n > 4 else "")
        L.append(f"| {c['claim']} | {'none' if not n else shown} |")
    best = next(r for r in rows if r["label"] == res["best"]["overall"])
    L += ["", f"best overall: {best['label']}", "", "| number | paper | best reading | default |",
          "| --- | ---: | ---: | ---: |"]
    for fig in ("fig3", "grid"):
        for k, v in PAPER[fig].items():
            L.append(f"| {fig} {k} | {v:.3f} | {best['numbers'][fig][k]:.3f} | "
                     f"{default['numbers'][fig][k]:.3f} |")
    for d, row in PAPER["fig7"].items():
        for k, v in row.items():
            L.append(f"| fig7 D={d} {k} | {v:.3f} | {best['numbers']['fig7'][str(d)][k]:.3f} | "
                     f"{default['numbers']['fig7'][str(d)][k]:.3f} |")
    return "\n".join(L)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("docs/data/forensics.json"))
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--from-json", action="store_true", help="only print, from --out")
    args = ap.parse_args(argv)
    if not args.from_json:
        def bar(done: int, total: int) -> None:
            if done % 20 == 0 or done == total:
                print(f"  {done}/{total} configurations", file=sys.stderr, flush=True)

        res = forensics(progress=bar)
        data = {"settings": res.settings, "best": res.best, "claims": res.claims,
                "rows": list(res.rows)}
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(data, indent=1, default=str) + "\n")
    data = json.loads(args.out.read_text())
    if args.markdown:
        print(markdown(data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
