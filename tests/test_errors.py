"""The error types survive a trip to a worker process and back (pickle), whole."""

from __future__ import annotations

import pickle

import pytest

from goeformal._validation import check_interval
from goeformal.errors import ImpossibleObservationError, InvalidArgument


def test_joint_constraint_names_both_arguments_and_pickles_whole() -> None:
    with pytest.raises(InvalidArgument) as info:
        check_interval(0.7, 0.6, "l_min", "l_max", low=0.0, high=1.0)
    exc = info.value
    assert (exc.argument, exc.arguments) == ("l_min", ("l_min", "l_max"))
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is InvalidArgument
    assert (back.argument, back.arguments, str(back)) == (exc.argument, exc.arguments, str(exc))


def test_single_argument_errors_and_impossible_observations_pickle_whole() -> None:
    one = InvalidArgument("beta", "beta must be >= 0.0, got -1.0")
    back = pickle.loads(pickle.dumps(one))
    assert (back.argument, back.arguments, str(back)) == ("beta", ("beta",), str(one))
    imp = ImpossibleObservationError(3, "a pull where σ allows none")
    back = pickle.loads(pickle.dumps(imp))
    assert type(back) is ImpossibleObservationError
    assert (back.step, back.argument, back.arguments, str(back)) == (
        3, "pulls", ("pulls",), str(imp))


def test_a_bare_string_for_also_is_one_argument() -> None:
    exc = InvalidArgument("l_min", "l_min must be <= l_max", also="l_max")
    assert exc.arguments == ("l_min", "l_max")
    exc.add_note("from a worker")
    back = pickle.loads(pickle.dumps(exc))
    assert back.arguments == ("l_min", "l_max") and back.__notes__ == ["from a worker"]
