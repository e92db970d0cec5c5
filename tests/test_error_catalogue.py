"""docs/errors.md: every catalogued bad input is refused as documented, and the page is current."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

from goeformal.errors import InvalidArgument

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "error_catalogue", ROOT / "docs" / "scripts" / "error_catalogue.py"
)
cat = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = cat  # dataclasses look their module up there
_spec.loader.exec_module(cat)

ROWS = cat._rows()


@pytest.mark.parametrize("row", ROWS, ids=[f"{r.entry}:{r.bad}" for r in ROWS])
def test_each_bad_input_is_refused_naming_its_argument(row):
    exc = cat.outcome(row)
    assert isinstance(exc, InvalidArgument), f"{row.entry} with {row.bad} gave {exc!r}"
    assert exc.argument == row.argument, (exc.argument, str(exc))
    assert re.search(rf"(?<![\w.]){re.escape(row.argument)}(?!\w)", str(exc)), str(exc)


@pytest.mark.parametrize(("args", "option"), cat.CLI_CASES,
                         ids=[" ".join(args) for args, _ in cat.CLI_CASES])
def test_each_bad_command_gives_one_error_line(args, option):
    rc, out, err = cat.cli_outcome(args)
    assert rc in (1, 2), (rc, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    if option is None:  # no option at fault: the message alone
        assert not lines[0].startswith(("error: --", "error: WHICH")), err
    else:
        assert rc == 1 and lines[0].startswith(f"error: {option}: "), err


def test_errors_page_is_current():
    page = (ROOT / "docs" / "errors.md").read_text(encoding="utf-8")
    assert page == cat.render(), (
        "docs/errors.md is stale: python docs/scripts/error_catalogue.py > docs/errors.md"
    )
