"""No documentation, proof or check cites the removed ``docs/errata_parts/`` folder (merged
into ``docs/errata.md``, cite its numbered items instead) or a machine-specific
interpreter ``/work/venv/...`` (a user's clone has ``.venv/``, created by ``.ci/setup``).

That every ``proofs/``, ``checks/``, ``tests/``, ``docs/``, ``goeformal/`` path a proof
mentions exists is checked by ``proofs/test_proofs.py::test_proof_references_exist``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCANNED = sorted(
    [
        ROOT / "README.md",
        *(ROOT / "docs").glob("*.md"),
        *(ROOT / "docs" / "tutorials").glob("*.md"),
        *(ROOT / "docs" / "scripts").glob("*.py"),
        *(ROOT / "docs" / "img").glob("*.py"),
        *(ROOT / "proofs").glob("*.md"),
        *(ROOT / "proofs").glob("cert_*.py"),
        *(ROOT / "checks").glob("*.py"),
        *(ROOT / "goeformal").rglob("*.py"),
    ]
)
# (forbidden text, what to write instead)
STALE = {
    "docs/errata_parts": "docs/errata.md and its item number (folder merged into errata.md)",
    "/work/venv": ".venv/bin/python (the venv .ci/setup creates), not a machine's path",
}


def stale_references(text: str) -> list[str]:
    """One ``line N: ... -> use ...`` message per line of ``text`` with a forbidden string."""
    return [
        f"line {n}: {bad!r} -> use {fix}"
        for n, line in enumerate(text.splitlines(), 1)
        for bad, fix in STALE.items()
        if bad in line
    ]


def test_stale_references_detects_old_content() -> None:
    old = (
        "paper prints `M x = 1` (erratum 5, `docs/errata_parts/05-theorem1-lp.md`).\n"
        "fine: `docs/errata.md`, item 5; .venv/bin/python proofs/cert_bridge.py\n"
        "    /work/venv/bin/python proofs/cert_bridge.py\n"
    )
    hits = stale_references(old)
    assert len(hits) == 2 and hits[0].startswith("line 1:") and hits[1].startswith("line 3:")
    assert stale_references(old.splitlines()[1]) == []


def test_scanned_files_exist() -> None:
    names = {p.relative_to(ROOT).as_posix() for p in SCANNED}
    assert {"README.md", "docs/errata.md", "proofs/compact_lp.md", "checks/search.py"} <= names


@pytest.mark.parametrize("path", SCANNED, ids=[p.relative_to(ROOT).as_posix() for p in SCANNED])
def test_no_stale_references(path: Path) -> None:
    hits = stale_references(path.read_text(encoding="utf-8"))
    assert not hits, f"{path.relative_to(ROOT)}: " + "; ".join(hits)
