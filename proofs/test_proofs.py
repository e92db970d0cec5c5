"""Run every exact certificate ``proofs/cert_*.py`` and check that every proof names a
check that exists.

Each certificate is a script (exact ``fractions.Fraction`` arithmetic, then a comparison
with goeformal's floating-point answer) that ends by printing ``OK``; it exits non-zero
on the first failed assertion.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CERTS = sorted(HERE.glob("cert_*.py"))
PROOFS = sorted(p for p in HERE.glob("*.md") if p.name != "compact_lp.md")


@pytest.mark.parametrize("script", CERTS, ids=[p.stem for p in CERTS])
def test_certificate(script: Path) -> None:
    res = subprocess.run(
        [sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, f"{script.name} failed:\n{res.stdout}\n{res.stderr}"
    assert res.stdout.strip().splitlines()[-1] == "OK", res.stdout


def test_there_are_certificates_and_proofs() -> None:
    assert len(CERTS) >= 5 and len(PROOFS) >= 6


_REF = re.compile(r"`((?:proofs|checks)/[\w./-]+\.py)(?:::(\w+))?")


@pytest.mark.parametrize("proof", PROOFS, ids=[p.stem for p in PROOFS])
def test_proof_references_exist(proof: Path) -> None:
    """Every ``proofs/…py`` or ``checks/…py::test_name`` a proof cites exists, and each
    proof cites at least one certificate or check (its "Check" command)."""
    text = proof.read_text()
    refs = _REF.findall(text)
    assert refs, f"{proof.name} cites no certificate or check"
    for path, name in refs:
        f = ROOT / path
        assert f.is_file(), f"{proof.name} cites missing {path}"
        if name:
            assert re.search(rf"^def {name}\(", f.read_text(), re.M), (
                f"{proof.name} cites missing {path}::{name}"
            )
