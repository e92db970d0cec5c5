"""Run the Python code blocks of the documentation (README.md, docs/index.md,
docs/tutorials/*.md).

Each page's ```` ```python ```` blocks are executed in order, in one namespace per page,
in a fresh temporary working directory (also used by ``tempfile``), with matplotlib on
the Agg backend. Blocks marked ``python skip`` (write it ``python {.skip}`` on pages of
the mkdocs site: superfences renders only that form), or in another language
(``console``, ``bash``, ``json``, ``text``), are shown but not run. A failure names the
page and the line of the Markdown file where the failing block starts; tracebacks point
at lines of the Markdown file itself.
"""

from __future__ import annotations

import re
import sys
import tempfile
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted(
    [ROOT / "README.md", ROOT / "docs" / "index.md", *(ROOT / "docs" / "tutorials").glob("*.md")]
)

_FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})(?P<info>[^`]*)$")


@dataclass(frozen=True)
class Block:
    """A fenced code block: its info string words, first code line (1-based) and code."""

    info: tuple[str, ...]
    line: int
    code: str

    @property
    def runs(self) -> bool:
        return self.info[:1] == ("python",) and "skip" not in self.info[1:]


def code_blocks(text: str) -> list[Block]:
    """Fenced code blocks of a Markdown text (CommonMark fences, up to 3 spaces indent)."""
    blocks: list[Block] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, indent = m["fence"], len(m["indent"])
        info = tuple(m["info"].replace("{", " ").replace("}", " ").replace(".", " ").split())
        body: list[str] = []
        j = i + 1
        while j < len(lines):
            close = re.match(r"^ {0,3}(`{3,}|~{3,})\s*$", lines[j])
            if close and close[1][0] == fence[0] and len(close[1]) >= len(fence):
                break
            body.append(lines[j][indent:] if lines[j][:indent].strip() == "" else lines[j])
            j += 1
        else:
            raise ValueError(f"unclosed code fence at line {i + 1}")
        blocks.append(Block(info, i + 2, "\n".join(body) + "\n"))
        i = j + 1
    return blocks


def run_page(path: Path) -> int:
    """Execute the runnable blocks of ``path`` in one namespace; return how many ran."""
    namespace: dict[str, object] = {"__name__": "__docs__"}
    ran = 0
    for block in code_blocks(path.read_text(encoding="utf-8")):
        if not block.runs:
            continue
        # Pad with blank lines so that tracebacks show the Markdown file's line numbers.
        code = compile("\n" * (block.line - 1) + block.code, str(path), "exec")
        try:
            exec(code, namespace)
        except Exception as exc:
            rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
            raise AssertionError(
                f"{rel}: the python block starting at line {block.line} failed: "
                f"{type(exc).__name__}: {exc}"
            ) from exc
        ran += 1
    return ran


@pytest.fixture
def docs_env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    # tempfile.mkdtemp() & co. in the examples create their folders under tmp_path.
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    yield tmp_path
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close("all")


@pytest.mark.parametrize("path", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_page_examples_run(path, docs_env):
    assert path.is_file(), f"{path.relative_to(ROOT)} is missing"
    ran = run_page(path)
    if path.parent.name == "tutorials" or path.name == "README.md":
        assert ran > 0, f"{path.relative_to(ROOT)} has no runnable python block"


def test_tutorials_exist():
    names = {p.stem for p in PAGES if p.parent.name == "tutorials"}
    assert {"own_chain", "equilibrium", "check_theorem"} <= names


SAMPLE = """\
Text.

```python
x = 1
```

```python skip
raise RuntimeError("not run")
```

```python {.skip}
raise RuntimeError("not run either")
```

```console
$ goeformal --help
```

- a list
  ```python
  y = x + 1
  ```

````markdown
```python
raise RuntimeError("inside an outer fence: not a block of its own")
```
````
"""


def test_block_extraction_and_markers():
    blocks = code_blocks(SAMPLE)
    assert [b.info for b in blocks] == [("python",), ("python", "skip"), ("python", "skip"),
                                        ("console",), ("python",), ("markdown",)]
    assert [b.runs for b in blocks] == [True, False, False, False, True, False]
    assert blocks[0].line == 4 and blocks[0].code == "x = 1\n"
    assert blocks[4].code == "y = x + 1\n"


def test_failure_names_page_and_line(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# t\n\n```python\nok = 1\n```\n\n```python\nassert ok == 2\n```\n")
    with pytest.raises(AssertionError, match=r"page\.md: the python block starting at line 8 "
                                             r"failed: AssertionError") as info:
        run_page(page)
    # the traceback points at the Markdown line of the failing statement
    frames = traceback.extract_tb(info.value.__cause__.__traceback__)
    assert (str(page), 8) in [(f.filename, f.lineno) for f in frames]
