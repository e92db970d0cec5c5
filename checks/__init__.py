"""Property-based checks of goeformal (issue 6).

A package so that its modules (``checks.search``, ``checks.conftest``) cannot collide with
same-named helper modules elsewhere on ``sys.path``. The ``check_*.py`` files hold the
``@given`` wrappers; the strategies, the oracles and the properties are the public
:mod:`goeformal.testing.strategies`, :mod:`goeformal.testing.oracles` and
:mod:`goeformal.testing.properties` (issue 15), the properties also called by
:mod:`checks.test_mutants`.
"""
