"""Every error class of errors.py survives pickle (how the two-process Jacobi's worker sends its
errors): the same class, message, attributes and exit code; and a child's exit is described for
any signal, the real-time ones included."""

from __future__ import annotations

import inspect
import pickle
import signal

import pytest
from vtol_cosim import errors
from vtol_cosim.errors import (
    ConfigurationError,
    FmuError,
    InitializationError,
    Interrupted,
    NativeExit,
    OutputError,
    Problem,
    SimulationEnded,
    StepFailure,
    ValidationError,
    VtolCosimError,
    describe_exit,
)

EXAMPLES = [
    VtolCosimError("something failed"),
    ConfigurationError("must be positive", file="a.ssd", element="Connection line 4", variable="x"),
    ConfigurationError("bad\nvalue"),
    ValidationError(
        [Problem("unknown unit", file="b.ssv", element="ssv:Unit"), Problem("w", severity="warning")]
    ),
    FmuError("Plant", "fmi2Instantiate", None, "no binary"),
    StepFailure("Plant", "fmi2DoStep", 12.5, "returned error: NaN"),
    SimulationEnded("Plant", "fmi2DoStep", 3.0, "fmi2Discard with fmi2Terminated"),
    OutputError("/tmp/out/results.csv", "No space left on device; kept 10 rows"),
    InitializationError("outputs did not settle in 20 initialisation iterations: A.y"),
    Interrupted(signal.SIGTERM, 4.25),
    NativeExit(0, 1.5),
]


def test_the_examples_cover_every_error_class():
    classes = {
        cls
        for _, cls in inspect.getmembers(errors, inspect.isclass)
        if issubclass(cls, BaseException) and cls.__module__ == errors.__name__
    }
    assert classes == {type(error) for error in EXAMPLES}


@pytest.mark.parametrize("error", EXAMPLES, ids=lambda e: type(e).__name__)
def test_every_error_round_trips_pickle(error):
    copy = pickle.loads(pickle.dumps(error))
    assert type(copy) is type(error)
    assert str(copy) == str(error)
    assert copy.args == error.args
    assert vars(copy) == vars(error)
    assert getattr(copy, "exit_code", None) == getattr(error, "exit_code", None)


def test_an_exit_is_described_for_every_signal_and_code():
    assert describe_exit(-signal.SIGKILL) == "killed by SIGKILL"
    assert describe_exit(-(signal.SIGRTMIN + 1)) == f"killed by signal {signal.SIGRTMIN + 1}"
    assert describe_exit(3) == "exit code 3"
    assert str(Interrupted(signal.SIGRTMIN + 1)) == f"interrupted by signal {signal.SIGRTMIN + 1}"
