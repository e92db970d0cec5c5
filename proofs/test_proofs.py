"""Run every exact certificate ``proofs/cert_*.py`` and check that every path a proof
names exists.

Each certificate is a script (exact ``fractions.Fraction`` arithmetic, then a comparison
with goeformal's floating-point answer) that ends by printing ``OK``; it exits non-zero
on the first failed claim. Claims are checked with ``_exact.require`` (which raises
``CertificateError``), never with ``assert``, which ``python -O`` strips: each certificate
is run both ways, no certificate contains an ``assert`` statement, and a certificate fed a
wrong goeformal answer fails under ``-O`` too.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CERTS = sorted(HERE.glob("cert_*.py"))
PROOFS = sorted(HERE.glob("*.md"))


def _run(args: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )


@pytest.mark.parametrize("optimize", [False, True], ids=["plain", "python-O"])
@pytest.mark.parametrize("script", CERTS, ids=[p.stem for p in CERTS])
def test_certificate(script: Path, optimize: bool) -> None:
    res = _run([*(["-O"] if optimize else []), str(script)])
    assert res.returncode == 0, f"{script.name} failed:\n{res.stdout}\n{res.stderr}"
    assert res.stdout.strip().splitlines()[-1] == "OK", res.stdout


@pytest.mark.parametrize("script", [*CERTS, HERE / "_exact.py"], ids=lambda p: p.stem)
def test_certificate_has_no_assert_statement(script: Path) -> None:
    """``python -O`` would skip an ``assert``: every claim goes through ``require``."""
    tree = ast.parse(script.read_text())
    lines = [n.lineno for n in ast.walk(tree) if isinstance(n, ast.Assert)]
    assert not lines, f"{script.name}: assert statement(s) at line(s) {lines}; use require()"


# A certificate run with goeformal's exact smoother replaced by one that is off by a
# little: the certificate must reject it, with and without -O.
_WRONG_SMOOTHER = """
import runpy, sys
import numpy as np
import goeformal.eavesdropping as ev
real = ev.smooth
def wrong(model, pulls, **kw):
    res = real(model, pulls, **kw)
    post = np.array(res.posteriors)
    post[-1] = 0.9 * post[-1] + 0.1 / post.shape[1]
    return ev.SmoothingResult(post, res.loglik, res.smoother)
ev.smooth = wrong
sys.path.insert(0, "proofs")
runpy.run_path("proofs/cert_bridge.py", run_name="__main__")
"""


@pytest.mark.parametrize("optimize", [False, True], ids=["plain", "python-O"])
def test_false_certificate_fails(optimize: bool) -> None:
    res = _run([*(["-O"] if optimize else []), "-c", _WRONG_SMOOTHER])
    assert res.returncode != 0, f"a wrong smoother passed cert_bridge:\n{res.stdout}"
    assert "CertificateError" in res.stderr, res.stderr
    assert "OK" not in res.stdout.split(), res.stdout


def test_require_raises_under_python_O() -> None:
    code = (
        "import sys; sys.path.insert(0, 'proofs'); "
        "from _exact import require; require(1 == 2, 'x')"
    )
    res = _run(["-O", "-c", code])
    assert res.returncode == 1 and "CertificateError: x" in res.stderr, res.stderr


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
