"""One exception hierarchy for everything the master can refuse or meet while running.

Every message is one line that names the offending thing (file, element, variable, component,
FMI call, time), so the command line can print it as it is, without a traceback. Each class
carries the exit code the command line ends with (docs/errors.md lists them). Every class
pickles (`__reduce__` gives its constructor's arguments), so an error raised in another process
(the two-process Jacobi's worker) arrives as it was, with the same message and attributes.
"""

from __future__ import annotations

import re
import signal
from dataclasses import dataclass
from functools import partial
from pathlib import Path

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL_ERROR = 3
EXIT_FLIGHT_LOST = 4  # the run completed, but the aircraft left its flight envelope (study/envelope.py)

_CONTROL = re.compile(r"[\x00-\x1f\x7f]")


MAX_LINE = 2000  # characters of a message line: a value of 200 000 digits is not echoed whole


def one_line(text: str) -> str:
    """`text` with line breaks and other control characters shown as escapes (\\n, \\x07), and
    at most MAX_LINE characters: the middle of a longer one is left out (its start names the
    place, its end says what is wrong)."""
    text = _CONTROL.sub(lambda m: repr(m.group())[1:-1], text)
    if len(text) <= MAX_LINE:
        return text
    head, tail = text[: MAX_LINE - 500], text[-400:]
    return f"{head}[... {len(text) - len(head) - len(tail)} characters left out ...]{tail}"


class VtolCosimError(Exception):
    """Base of all errors of vtol-cosim: the command line prints `str(error)` and exits non-zero."""

    exit_code = EXIT_RUN_FAILED


class ConfigurationError(VtolCosimError):
    """Bad input: a file, an XML element, a variable or a command-line value that cannot be used.

    The message starts with the place: file, element (with its line where XML has one) and the
    variable, the latter left out when the element's name already shows it.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(
        self,
        message: str,
        *,
        file: str | Path | None = None,
        element: str | None = None,
        variable: str | None = None,
    ) -> None:
        self.file = None if file is None else str(file)
        self.element = element
        self.variable = variable
        self.detail = message
        super().__init__(one_line(f"{place(self.file, element, variable)}{message}"))

    def __reduce__(self) -> tuple:
        places = {"file": self.file, "element": self.element, "variable": self.variable}
        return partial(type(self), **places), (self.detail,)  # type: ignore[arg-type]


def place(file: str | None, element: str | None, variable: str | None) -> str:
    """`file: element: 'variable': ` (the parts that are given), the prefix of a configuration message."""
    shown_variable = None if variable is None or (element and variable in element) else f"'{variable}'"
    parts = [p for p in (file, element, shown_variable) if p]
    return "".join(f"{p}: " for p in parts)


@dataclass(frozen=True)
class Problem:
    """One problem of a configuration; `severity` is "error" or "warning"."""

    message: str
    file: str | None = None
    element: str | None = None
    variable: str | None = None
    severity: str = "error"

    def __str__(self) -> str:
        text = one_line(f"{place(self.file, self.element, self.variable)}{self.message}")
        return text if self.severity == "error" else f"{text} (warning)"


class ValidationError(ConfigurationError):
    """The configuration has problems; `problems` lists all of them, each with its place."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = list(problems)
        first = self.problems[0]
        others = len(self.problems) - 1
        more = (
            f" (and {others} more problem{'s' if others > 1 else ''}: vtol-cosim validate lists all)"
            if others
            else ""
        )
        super().__init__(
            f"{first.message}{more}", file=first.file, element=first.element, variable=first.variable
        )

    def __reduce__(self) -> tuple:
        return type(self), (self.problems,)


class FmuError(VtolCosimError):
    """An FMI call of one component failed: names the component, the call and the simulation time."""

    def __init__(self, component: str, call: str, time: float | None, detail: str) -> None:
        self.component = component
        self.call = call
        self.time = time
        self.detail = detail
        at = "" if time is None else f" at t = {time:.9g} s"
        super().__init__(one_line(f"{component}: {call}{at}: {detail}"))

    def __reduce__(self) -> tuple:
        return type(self), (self.component, self.call, self.time, self.detail)


class StepFailure(FmuError):
    """A step could not be completed: doStep refused (discard, error) or an output became non-finite."""


class SimulationEnded(FmuError):
    """An FMU ended the simulation (FMI 2.0: fmi2Discard with fmi2Terminated; FMI 3.0: terminateSimulation).

    Not a failure: the run stops and succeeds, with every result up to `time`, the last
    communication point every FMU reached (t + h when the FMU completed the step it ended in, else t).
    `detail` says how the FMU ended it.
    """


class NativeExit(VtolCosimError):
    """An FMU's native code called the C library's `exit(status)` while the flight ran: the process
    cannot go on, so the run fails (exit 1, whatever `status`) with the results up to `time`, the
    last communication point recorded, kept (master/process_guard.py)."""

    def __init__(self, status: int, time: float | None) -> None:
        self.status = status
        self.time = time
        at = "before the first communication point" if time is None else f"after t = {time:.9g} s"
        super().__init__(
            f"exit({status}) called by an FMU's native code {at}: refused (the process ended with "
            "the run failed, its results up to there kept)"
        )

    def __reduce__(self) -> tuple:
        return type(self), (self.status, self.time)


class OutputError(VtolCosimError):
    """A result file could not be written (a full disk, a vanished folder): names the file and,
    in `detail`, what happened and what was kept. Exit code 1: the run itself had started."""

    def __init__(self, file: str | Path, detail: str) -> None:
        self.file = str(file)
        self.detail = detail
        super().__init__(one_line(f"{self.file}: {detail}"))

    def __reduce__(self) -> tuple:
        return type(self), (self.file, self.detail)


class InitializationError(VtolCosimError):
    """The coupled outputs did not settle during initialisation within the allowed iterations."""


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal (Ctrl-C is SIGINT): not a VtolCosimError, as Ctrl-C is no failure.

    `time` is the last communication point recorded before it (None if the run had not started).
    The command line exits with 128 + the signal number: 130 for Ctrl-C, 143 for SIGTERM.
    """

    def __init__(self, signal_number: int = signal.SIGINT, time: float | None = None) -> None:
        self.signal_number = int(signal_number)
        self.time = time
        self.exit_code = 128 + self.signal_number
        at = "" if time is None else f" at t = {time:.9g} s"
        super().__init__(f"interrupted by {signal_name(self.signal_number)}{at}")

    def __reduce__(self) -> tuple:
        return type(self), (self.signal_number, self.time)


def signal_name(number: int) -> str:
    """`SIGKILL` for 9; real-time signals, which `signal.Signals` does not list, as `signal 35`."""
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def describe_exit(code: int) -> str:
    """How a child process ended, from its return code (negative: the signal that killed it)."""
    return f"killed by {signal_name(-code)}" if code < 0 else f"exit code {code}"
