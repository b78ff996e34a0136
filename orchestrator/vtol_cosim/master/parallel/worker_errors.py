"""Errors across the worker's pipe: rebuilt in the master with the very message of a serial run.

Our errors cannot go through pickle as they are (their constructors take the parts of the
message, `args` holds the finished text), so they travel as their parts.
"""

from __future__ import annotations

from vtol_cosim import errors
from vtol_cosim.errors import FmuError, VtolCosimError

Portable = tuple


def portable(error: BaseException) -> Portable:
    """What of `error` crosses the pipe: its class name and its constructor's arguments or text."""
    if isinstance(error, FmuError):
        return ("fmu", type(error).__name__, error.component, error.call, error.time, error.detail)
    return ("other", type(error).__name__, str(error))


def rebuilt(parts: Portable) -> Exception:
    """The exception `portable` described: our FmuError classes as they were; any other error of
    ours as VtolCosimError with its text; anything else (a bug) as a RuntimeError naming it."""
    kind, name = parts[0], parts[1]
    cls = getattr(errors, name, None)
    if kind == "fmu":
        cls = cls if isinstance(cls, type) and issubclass(cls, FmuError) else FmuError
        return cls(*parts[2:])
    if isinstance(cls, type) and issubclass(cls, VtolCosimError):
        error = VtolCosimError(parts[2])
        error.exit_code = cls.exit_code
        return error
    return RuntimeError(f"in the worker process: {name}: {parts[2]}")
