"""Run every exact certificate ``proofs/cert_*.py`` and check that every path a proof
names exists.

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
PROOFS = sorted(HERE.glob("*.md"))


@pytest.mark.parametrize("script", CERTS, ids=[p.stem for p in CERTS])
def test_certificate(script: Path) -> None:
    res = subprocess.run(
        [sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, f"{script.name} failed:\n{res.stdout}\n{res.stderr}"
    assert res.stdout.strip().splitlines()[-1] == "OK", res.stdout


def test_there_are_certificates_and_proofs() -> None:
    assert len(CERTS) >= 5 and len(PROOFS) >= 6


# A repository path a proof mentions: ``proofs/…``, ``checks/…``, ``tests/…``, ``docs/…`` or
# ``goeformal/…``, in backticks or not, optionally followed by a pytest node id
# ``::name[::name]``. The lookbehind keeps ``a/docs/x`` or ``x.docs/y`` from matching.
_REF = re.compile(r"(?<![\w./*-])((?:proofs|checks|tests|docs|goeformal)/[\w./*-]+)((?:::\w+)*)")
_RUNNABLE = re.compile(r"^(?:proofs|checks|tests)/.*\.py$")


def reference_errors(text: str, root: Path = ROOT) -> tuple[list[str], list[str]]:
    """``(paths, errors)``: every repository path ``text`` mentions (a ``::name`` node id
    stripped), and one message per path that does not exist under ``root``, per glob
    (``proofs/cert_*.py``) that matches nothing, and per ``path::name`` whose file does
    not define ``name`` (a ``def`` or ``class``; ``::Class::method`` checks each)."""
    paths: list[str] = []
    errors: list[str] = []
    for raw, node in _REF.findall(text):
        path = raw.rstrip(".")  # a path ending a sentence
        paths.append(path)
        if "*" in path:
            if not any(root.glob(path)):
                errors.append(f"{path} matches no file")
            continue
        f = root / path
        if not f.exists():
            errors.append(f"missing {path}")
            continue
        names = [n for n in node.split("::") if n]
        if names and not f.is_file():
            errors.append(f"{path}{node}: {path} is not a file")
            continue
        for name in names:
            if not re.search(
                rf"^[ \t]*(?:async[ \t]+)?(?:def|class)[ \t]+{name}\b", f.read_text(), re.M
            ):
                errors.append(f"missing {path}{node} (no def/class {name})")
    return paths, errors


def test_reference_errors_catches_stale_and_missing_paths() -> None:
    """The checker itself: a removed folder, a missing test, a glob that matches nothing
    and a path ending a sentence are all handled."""
    text = (
        "`docs/errata_parts/05-theorem1-lp.md`, `docs/errata_parts/06-*.md`,\n"
        "`checks/check_game.py::test_no_such_check`, tests/test_game.py::nope and\n"
        "see docs/errata.md. `proofs/cert_*.py`, `checks/check_game.py::test_strategy_counts`,\n"
        "`tests/test_game.py`, goeformal/game/lp.py, x/docs/ignored.md"
    )
    paths, errors = reference_errors(text)
    assert "docs/errata.md" in paths and not any("ignored" in p for p in paths)
    assert errors == [
        "missing docs/errata_parts/05-theorem1-lp.md",
        "docs/errata_parts/06-*.md matches no file",
        "missing checks/check_game.py::test_no_such_check (no def/class test_no_such_check)",
        "missing tests/test_game.py::nope (no def/class nope)",
    ]


@pytest.mark.parametrize("proof", PROOFS, ids=[p.stem for p in PROOFS])
def test_proof_references_exist(proof: Path) -> None:
    """Every ``proofs/``, ``checks/``, ``tests/``, ``docs/`` or ``goeformal/`` path a proof
    mentions exists (and every ``path::test_name`` names a test of that file), and each
    proof cites at least one certificate, check or test script (its "Check" command)."""
    paths, errors = reference_errors(proof.read_text())
    assert any(_RUNNABLE.match(p) for p in paths), f"{proof.name} cites no certificate or check"
    assert not errors, f"{proof.name}: " + "; ".join(errors)
