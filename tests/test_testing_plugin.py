"""The pytest plugin of goeformal.testing, and the done-when test of its tutorial.

The user's test file is the code block of ``docs/tutorials/testing.md`` that starts with
``# tests/test_my_countermeasure.py`` (extracted here, so the tutorial cannot go stale):
run by pytest in a fresh folder with ``--goeformal-profile=ci``, it passes for the
tutorial's periodic countermeasure on ergodic aperiodic chains, and fails with an
``AssertionError`` printing a counterexample (``P``, ``μ0``, the pull pattern, the
leakage) once ``my_countermeasure`` is MPI's ``σ`` (the tutorial's next block).
"""

from __future__ import annotations

import importlib.metadata
import re
import subprocess
import sys
from pathlib import Path

import pytest

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorials" / "testing.md"
_BLOCK = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)


def _block(first_line: str) -> str:
    found = [b for b in _BLOCK.findall(TUTORIAL.read_text(encoding="utf-8"))
             if b.startswith(first_line)]
    assert len(found) == 1, f"{TUTORIAL.name}: {len(found)} blocks start with {first_line!r}"
    return found[0]


def _plugin_args() -> list[str]:
    """Load the plugin by its entry point when goeformal is installed with it (``pip
    install``), else by module name (a checkout whose metadata predates the entry point)."""
    eps = importlib.metadata.entry_points(group="pytest11")
    if any(ep.name == "goeformal" and ep.value == "goeformal.testing.plugin" for ep in eps):
        return []
    return ["-p", "goeformal.testing.plugin"]


def _pytest(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *_plugin_args(), *args],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
    )


def test_the_tutorial_file_passes_for_pp_and_fails_for_mpi(tmp_path):
    user_file = _block("# tests/test_my_countermeasure.py")
    mpi = _block("# MPI's σ instead")
    (tmp_path / "test_pp.py").write_text(user_file, encoding="utf-8")
    ok = _pytest(tmp_path, "test_pp.py", "--goeformal-profile=ci")
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "goeformal: hypothesis profile goeformal-ci" in ok.stdout
    assert "3 passed" in ok.stdout, ok.stdout

    (tmp_path / "test_mpi.py").write_text(user_file + "\n\n" + mpi, encoding="utf-8")
    bad = _pytest(tmp_path, "test_mpi.py", "--goeformal-profile=ci", "-q", "-k", "leak_free")
    out = bad.stdout
    assert bad.returncode == 1, out + bad.stderr
    assert "AssertionError: not leak-free" in out, out
    assert "source=MarkovSource(" in out, out  # hypothesis's shrunk example
    for part in ("P  = [[", "μ0 = [", "Bob: TimingPolicy(sigma=", "pull pattern y(0..6) = ",
                 "leakage L_E(n=6; D="):
        assert part in out, (part, out)


def test_help_shows_the_option(tmp_path):
    res = _pytest(tmp_path, "--help")
    assert res.returncode == 0 and "--goeformal-profile" in res.stdout


def test_profiles_are_left_alone_unless_asked(tmp_path):
    (tmp_path / "test_p.py").write_text(
        "from hypothesis import settings\n\n\n"
        "def test_profile():\n"
        "    print('PROFILE', settings.get_current_profile_name(), settings().max_examples)\n",
        encoding="utf-8",
    )
    plain = _pytest(tmp_path, "test_p.py", "-q", "-s")
    assert "PROFILE default 100" in plain.stdout, plain.stdout
    for arg in ("--goeformal-profile=thorough", "--hypothesis-profile=goeformal-thorough"):
        asked = _pytest(tmp_path, "test_p.py", "-q", "-s", arg)
        assert "PROFILE goeformal-thorough 5000" in asked.stdout, (arg, asked.stdout)
    wrong = _pytest(tmp_path, "test_p.py", "--goeformal-profile=fast")
    assert wrong.returncode != 0 and "must be one of" in wrong.stderr


def test_loads_without_hypothesis(tmp_path):
    """An install without hypothesis: pytest runs, the option says what is missing."""
    (tmp_path / "test_x.py").write_text("def test_x():\n    assert True\n", encoding="utf-8")
    code = (
        "import sys\n"
        "class NoHypothesis:  # as if it were not installed\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'hypothesis':\n"
        "            raise ModuleNotFoundError(f'No module named {name!r}', name=name)\n"
        "sys.meta_path.insert(0, NoHypothesis())\n"
        "import pytest\n"
        "code = pytest.main(sys.argv[1:])\n"
        "assert 'hypothesis' not in sys.modules\n"
        "sys.exit(code)\n"
    )
    base = [sys.executable, "-c", code, "-p", "no:cacheprovider", "-p", "no:hypothesispytest",
            *_plugin_args(), "test_x.py", "-q"]
    run = subprocess.run(base, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    asked = subprocess.run([*base, "--goeformal-profile=ci"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
    assert asked.returncode != 0 and "need hypothesis" in asked.stderr, asked.stderr


@pytest.mark.parametrize("name", ["goeformal_oracles", "goeformal_exact_leakage"])
def test_fixtures(name, request):
    value = request.getfixturevalue(name)
    if name == "goeformal_oracles":
        assert callable(value.exact_posteriors) and callable(value.path_leakage_distribution)
    else:
        from goeformal.testing import exact_leakage

        assert value is exact_leakage
