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
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorials" / "testing.md"
_BLOCK = re.compile(r"^```python\n(.*?)^```$", re.S | re.M)


def _block(first_line: str) -> str:
    found = [b for b in _BLOCK.findall(TUTORIAL.read_text(encoding="utf-8"))
             if b.startswith(first_line)]
    assert len(found) == 1, f"{TUTORIAL.name}: {len(found)} blocks start with {first_line!r}"
    return found[0]


#: The variables by which hypothesis (6.17x, ``is_in_ci``) recognises a CI server.
_CI_VARIABLES = {"CI", "__TOX_ENVIRONMENT_VARIABLE_ORIGINAL_CI", "TF_BUILD", "bamboo.buildKey",
                 "BUILDKITE", "CIRCLECI", "CIRRUS_CI", "CODEBUILD_BUILD_ID", "GITHUB_ACTIONS",
                 "GITLAB_CI", "HEROKU_TEST_RUN_ID", "TEAMCITY_VERSION"}


def _env() -> dict[str, str]:
    """The environment minus anything that would stop pytest from autoloading plugins:
    every run below loads the plugin through its ``pytest11`` entry point, never ``-p``."""
    return {k: v for k, v in os.environ.items() if k != "PYTEST_DISABLE_PLUGIN_AUTOLOAD"}


def _pytest(tmp_path: Path, *args: str,
            env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args],
        cwd=tmp_path, capture_output=True, text=True, timeout=600,
        env=_env() if env is None else env,
    )


def test_the_installed_distribution_declares_the_entry_point():
    """``pip install goeformal`` registers the plugin: the installed metadata has the
    ``pytest11`` entry point ``goeformal = goeformal.testing.plugin``, as pyproject.toml
    declares, and it is the distribution this checkout's package belongs to."""
    try:
        dist = importlib.metadata.distribution("goeformal")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a bare checkout
        pytest.skip("goeformal is not installed (pip install -e .)")
    ours = [ep for ep in dist.entry_points if ep.group == "pytest11"]
    assert [(ep.name, ep.value) for ep in ours] == [("goeformal", "goeformal.testing.plugin")]
    assert any(ep.name == "goeformal" and ep.value == "goeformal.testing.plugin"
               for ep in importlib.metadata.entry_points(group="pytest11"))
    with (ROOT / "pyproject.toml").open("rb") as f:
        declared = tomllib.load(f)["project"]["entry-points"]["pytest11"]
    assert declared == {"goeformal": "goeformal.testing.plugin"}
    import goeformal

    assert Path(goeformal.__file__).resolve().parent == ROOT / "goeformal"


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
    """No ``-p``: pytest finds the plugin by its entry point (from a folder outside the
    checkout, so no conftest can load it)."""
    res = _pytest(tmp_path, "--help")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "--goeformal-profile" in res.stdout, res.stdout


def test_profiles_are_left_alone_unless_asked(tmp_path):
    (tmp_path / "test_p.py").write_text(
        "from hypothesis import settings\n\n\n"
        "def test_profile():\n"
        "    print('PROFILE', settings.get_current_profile_name(), settings().max_examples)\n",
        encoding="utf-8",
    )
    # Without the option the active profile is whatever hypothesis picks without the
    # plugin: "default", or "ci" where hypothesis detects a CI server. Both environments
    # are run (the CI variables removed, then CI=true), so the test means the same on a
    # laptop and on CI.
    local = {k: v for k, v in _env().items() if k not in _CI_VARIABLES}
    for env, expected in ((local, "PROFILE default 100"), ({**local, "CI": "true"}, None)):
        plain = _pytest(tmp_path, "test_p.py", "-q", "-s", env=env)
        alone = _pytest(tmp_path, "test_p.py", "-q", "-s", "-p", "no:goeformal", env=env)
        line = re.search(r"^PROFILE .*$", plain.stdout, re.M)
        base = re.search(r"^PROFILE .*$", alone.stdout, re.M)
        assert line is not None and base is not None, (plain.stdout, alone.stdout)
        assert not line.group(0).startswith("PROFILE goeformal-"), plain.stdout
        assert base.group(0) == line.group(0), (plain.stdout, alone.stdout)
        if expected is not None:
            assert line.group(0) == expected, plain.stdout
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
            "test_x.py", "-q"]
    run = subprocess.run(base, cwd=tmp_path, capture_output=True, text=True, timeout=300,
                         env=_env())
    assert run.returncode == 0, run.stdout + run.stderr
    asked = subprocess.run([*base, "--goeformal-profile=ci"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=300, env=_env())
    assert asked.returncode != 0 and "need hypothesis" in asked.stderr, asked.stderr


@pytest.mark.parametrize("name", ["goeformal_oracles", "goeformal_exact_leakage"])
def test_fixtures(name, request):
    value = request.getfixturevalue(name)
    if name == "goeformal_oracles":
        assert callable(value.exact_posteriors) and callable(value.path_leakage_distribution)
    else:
        from goeformal.testing import exact_leakage

        assert value is exact_leakage
