"""Faulty toy FMU: y = t, and from the step that starts at t >= t_fail on, the failure `mode` picks.

Derived from VtolSlave, so an exception never reaches pythonfmu (it would become fmi2Fatal and
later crash the process): VtolSlave logs it as an error and discards the step.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time

from vtol_fmi import Var, VtolSlave, real

NONE, RAISE, DISCARD, NAN, RAISE_AT_INIT = 0, 1, 2, 3, 4
FORK, EXIT, GRANDCHILD, DEAF, SYS_EXIT, EXEC, POSIX_EXIT = 1, 2, 3, 4, 5, 6, 7  # what `process` does to the process, once, at t_fail


class Faulty(VtolSlave):
    """y(t) = t until it fails; with `talk` = 1 it logs one message per step naming its instance;
    `sleep` makes each step from t_fail on take that long, `wander` changes the working directory."""

    DESCRIPTION = "Toy FMU that fails on purpose (raises, discards, outputs NaN) for testing the master"
    VARIABLES = (
        real("u", "input", "m/s", "an input, only so that the toy can be connected"),
        real("y", "output", "s", "the time at the end of the last step"),
        real("t_fail", "parameter", "s", "the first step starting at or after it fails", start=1e9),
        Var(
            "mode",
            "parameter",
            "1",
            "0 none, 1 raise in do_step, 2 discard, 3 NaN output, 4 raise in exit_initialization_mode",
            0,
            min=0,
            max=4,
        ),
        Var("talk", "parameter", "1", "1: log a message per step naming the instance", 0, min=0, max=1),
        Var("seed", "parameter", "1", "unused: a seed parameter for the --seed tests", 1, min=0),
        real("sleep", "parameter", "s", "wall-clock time of each step from t_fail on", start=0.0),
        Var("wander", "parameter", "1", "1: change the working directory to / in each step", 0, min=0, max=1),
        Var(
            "process",
            "parameter",
            "1",
            "at t_fail: 1 os.fork() (both go on), 2 os._exit(0), 3 fork a child that sleeps 30 s "
            "holding every descriptor, 4 ignore SIGTERM and sleep 30 s, 5 sys.exit(0), "
            "6 os.execv('/bin/true'), 7 posix._exit(0) (os's own module, reached past os)",
            0,
            min=0,
            max=7,
        ),
    )

    def exit_initialization_mode(self) -> None:
        if self.mode == RAISE_AT_INIT:
            raise RuntimeError("cannot initialise (mode 4)")
        self.y = 0.0

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.talk:
            self.log(f"{self.instance_name} steps from t = {current_time:.6g} s")
        self.y = current_time + step_size
        if self.wander:
            os.chdir("/")
        if current_time < self.t_fail - 1e-12:
            return True
        if self.process and not getattr(self, "_done_to_process", False):
            self._done_to_process = True
            self._do_to_process()
        if self.sleep > 0:
            time.sleep(self.sleep)
        if self.mode == RAISE:
            raise ValueError(f"{self.instance_name} broke down on purpose")
        if self.mode == NAN:
            self.y = math.nan
        return self.mode != DISCARD

    def _do_to_process(self) -> None:
        if self.process == FORK:
            os.fork()
        elif self.process == EXIT:
            os._exit(0)
        elif self.process == GRANDCHILD and os.fork() == 0:
            time.sleep(30)
            os._exit(0)
        elif self.process == EXEC:
            os.execv("/bin/true", ["true"])
        elif self.process == SYS_EXIT:
            sys.exit(0)
        elif self.process == POSIX_EXIT:
            import posix

            posix._exit(0)
        elif self.process == DEAF:
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            time.sleep(30)
