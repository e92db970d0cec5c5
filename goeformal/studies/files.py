"""Writing result files atomically: the one place that does it.

Every file a study writes goes to a temporary name in the same folder and is renamed into
place only when complete, so an interrupted run (Ctrl-C, a crash) never leaves a
half-written CSV, JSON or figure behind. ``should_stop`` (a callable returning ``bool``)
is polled just before the rename: a run asked to stop commits nothing more.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

__all__ = ["StopCheck", "atomic_path", "check_stop", "save_figure", "write_csv", "write_json"]

#: ``should_stop()`` -> ``True`` when the caller wants the run to end at the next safe
#: point (the CLI's Ctrl-C handler); the study then raises ``KeyboardInterrupt`` there.
StopCheck = Callable[[], bool]


def check_stop(should_stop: StopCheck | None) -> None:
    """Raise ``KeyboardInterrupt`` if ``should_stop()`` says so (a safe point)."""
    if should_stop is not None and should_stop():
        raise KeyboardInterrupt


@contextlib.contextmanager
def atomic_path(path: Path, should_stop: StopCheck | None = None) -> Iterator[Path]:
    """Yield a temporary sibling of ``path`` to write; rename it onto ``path`` on success,
    delete it on any exception (``KeyboardInterrupt`` included)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.stem}.tmp{path.suffix}")
    try:
        check_stop(should_stop)
        yield tmp
        check_stop(should_stop)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_csv(
    rows: Sequence[dict[str, Any]],
    path: Path,
    *,
    fieldnames: Sequence[str] | None = None,
    should_stop: StopCheck | None = None,
) -> Path:
    """Write ``rows`` (dicts with the same keys) as a CSV file, atomically."""
    with atomic_path(path, should_stop) as tmp, tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(fieldnames or rows[0]))
        w.writeheader()
        w.writerows(rows)
    return Path(path)


def write_json(obj: Any, path: Path, *, should_stop: StopCheck | None = None) -> Path:
    """Write ``obj`` as indented, strict JSON (no NaN), atomically."""
    with atomic_path(path, should_stop) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, allow_nan=False))
    return Path(path)


def save_figure(
    fig: Any, out: Path, stem: str, *, dpi: int = 150, should_stop: StopCheck | None = None
) -> Path:
    """Save a matplotlib figure as ``<stem>.png`` and ``<stem>.pdf`` in ``out``, atomically;
    return the PNG path."""
    out = Path(out)
    png = out / f"{stem}.png"
    for path in (png, out / f"{stem}.pdf"):
        with atomic_path(path, should_stop) as tmp:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    return png
