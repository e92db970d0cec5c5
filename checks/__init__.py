"""Property-based checks of goeformal (issue 6).

A package so that ``checks.strategies`` and ``checks.properties`` cannot collide with
same-named helper modules elsewhere on ``sys.path``. The ``check_*.py`` files hold the
``@given`` wrappers; the properties themselves are plain functions in
:mod:`checks.properties`, also called by :mod:`checks.test_mutants`.
"""
