"""Hypothesis profiles for ``checks/``.

* ``ci`` (default): 1000 examples per ``@given`` check, derandomized (the same examples on
  every run and every machine, no example database), no deadline, and ``print_blob`` so a
  failure prints the ``@reproduce_failure`` line that replays it. ``pytest checks proofs``
  takes about 2 minutes on one core (``-n 2`` with pytest-xdist roughly halves it).
* ``thorough``: 20000 examples per check, fresh random seeds, the example database on:
  for a longer hunt before a release.
* ``dev``: 50 examples, for editing.

Select with ``HYPOTHESIS_PROFILE=thorough pytest checks`` or
``pytest checks --hypothesis-profile=thorough`` (the command-line option wins: this file
is an initial conftest, loaded before hypothesis's plugin applies the option).

The existence checks (``hypothesis.find``) scale their budget with the profile through
:func:`checks.search.find_example`.

The settings these profiles share with the public ``goeformal-ci`` and
``goeformal-thorough`` profiles come from :mod:`goeformal.testing.profiles`; ``ci`` runs
more examples than ``goeformal-ci`` (the project's own theorems deserve them).
"""

from __future__ import annotations

import os

from hypothesis import settings

from goeformal.testing.profiles import common_settings

_COMMON = common_settings()

settings.register_profile("ci", max_examples=1000, derandomize=True, database=None, **_COMMON)
settings.register_profile("thorough", max_examples=20_000, **_COMMON)
settings.register_profile("dev", max_examples=50, derandomize=True, database=None, **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
