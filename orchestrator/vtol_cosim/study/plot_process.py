"""The plot process: draws flights' PNGs (plots.py) in a process of its own, so that matplotlib's
import overlaps the flight and the drawing overlaps the writing of results.mat.

Apart from plots.py, which imports numpy, so that the CLI starts it before its own imports
(about 60 ms earlier on the project machine, all of it on a short flight's critical path).
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from vtol_cosim.cpu_load import load_average

if TYPE_CHECKING:
    from vtol_cosim.study.plots import FlightData


def fork_pays(busy: Callable[[], float] = load_average) -> bool:
    """Whether the plots of a flight are worth drawing on two processes: while other work leaves a
    CPU free (`busy`: the session's `CpuWindow.others_busy`). The fork costs 0.3-0.4 s of CPU a
    flight of its own (measured on the busy project machine), which only a CPU that would otherwise
    idle repays."""
    try:
        return busy() < len(os.sched_getaffinity(0)) - 1
    except AttributeError:  # no affinity (Windows, macOS): no fork either
        return False


class PlotProcess:
    """Renders flights' plots in a process of its own: started before the flight so that matplotlib's
    import (0.3-0.6 s) runs on the other core meanwhile, then given a flight with `submit` and
    waited for with `wait`. Jobs and answers go through its stdin and stdout (a pickle in, one JSON
    line out), its stderr into a file (read for the reason when it fails: a pipe could fill and stall
    it); it ignores Ctrl-C (the run in front decides) and ends when its stdin closes."""

    def __init__(self, busy: Callable[[], float] = load_average) -> None:
        self._busy = busy
        self._stderr = tempfile.TemporaryFile()
        self._process = subprocess.Popen(
            [sys.executable, "-c", "from vtol_cosim.study.plots import serve; serve()"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._stderr,
            start_new_session=True,
            env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},  # see _can_fork
        )
        assert self._process.stdin is not None and self._process.stdout is not None  # pipes, asked for
        self._stdin, self._stdout = self._process.stdin, self._process.stdout
        self._pending = 0

    @property
    def alive(self) -> bool:
        return self._process.poll() is None and not self._stdin.closed

    def submit(self, data: FlightData, out_dir: Path, fork: bool | None = None) -> None:
        """Draw a flight's plots into `out_dir`; `fork`: on two processes where it can (default: where
        it pays, `fork_pays`)."""
        job = (data, str(out_dir), fork_pays(self._busy) if fork is None else fork)
        try:
            pickle.dump(job, self._stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self._stdin.flush()
        except BrokenPipeError:
            self._fail()
        self._pending += 1

    def wait(self) -> list[Path]:
        """The files of every flight submitted since the last wait, once they are written."""
        files: list[Path] = []
        while self._pending:
            line = self._stdout.readline()
            self._pending -= 1
            if not line:
                self._fail()
            files += [Path(p) for p in json.loads(line)]
        return files

    def close(self) -> None:
        """End the process: at once if it has nothing to draw, else once it has drawn it."""
        try:
            self._stdin.close()
        except BrokenPipeError:
            pass
        if not self._pending:
            self._process.terminate()
        self._process.wait()
        self._stdout.close()
        self._stderr.close()

    def _fail(self) -> None:
        self._pending = 0
        try:
            self._stdin.close()
        except BrokenPipeError:
            pass
        self._process.wait()
        self._stderr.seek(0)
        message = self._stderr.read().decode("utf-8", "replace").strip().splitlines()
        self._stdout.close()
        self._stderr.close()
        raise OSError(f"plots not written: {message[-1] if message else f'exit {self._process.returncode}'}")


@dataclass(frozen=True)
class Drawing:
    """The plots of one flight being drawn by the plot process."""

    process: PlotProcess
    paths: tuple[Path, ...]
    deferred: bool

    def wait(self) -> list[Path]:
        """The files once written (inside `drawn_at_end`, at once: the block's end waits for them)."""
        return list(self.paths) if self.deferred else self.process.wait()


class Plotter:
    """A session's plot process (`vtol_cosim.Session.plots`): started when first needed (or early,
    `start`), reused by the session's later flights, ended by `close`. `busy`: what other work
    keeps busy (the session's CPU window), which decides whether a flight's plots fork."""

    def __init__(self, busy: Callable[[], float] = load_average) -> None:
        self._busy = busy
        self._process: PlotProcess | None = None
        self._deferred = False

    def start(self) -> PlotProcess:
        """The session's `PlotProcess`, started now if none is running."""
        if self._process is None or not self._process.alive:
            self._process = PlotProcess(self._busy)
        return self._process

    def close(self) -> None:
        """End the plot process, if one is running (once it has drawn what it was given)."""
        process, self._process = self._process, None
        if process is not None and process.alive:
            process.close()

    @contextmanager
    def drawn_at_end(self) -> Iterator[None]:
        """Within the block, each flight's plots are waited for when the block ends instead of when
        its run ends, so that the next flight starts while they are drawn (`vtol-cosim paper`)."""
        self._deferred = True
        try:
            yield
        except BaseException:
            self._deferred = False
            self.close()  # lets what was submitted finish, reports nothing over the error in flight
            raise
        self._deferred = False
        if self._process is not None and self._process.alive:
            self._process.wait()

    def submit_flight(self, data: FlightData, out_dir: Path, paths: tuple[Path, ...]) -> Drawing:
        """Hand a flight's plots (to be written as `paths`) to the plot process, started now if none was."""
        process = self.start()
        process.submit(data, out_dir)
        return Drawing(process, paths, self._deferred)
