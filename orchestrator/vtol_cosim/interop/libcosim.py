"""Run an SSP with libcosim, the Open Simulation Platform's C++ master (through libcosimpy).

A thin, honest runner for comparisons and benchmarks: it hands the SSP to libcosim unchanged,
steps it in chunks (one C call per chunk, so Python costs nothing per step) and reads every Real
and Integer output back from a buffered time-series observer. libcosimc has no time series for
Boolean or String variables, so those are not recorded.

libcosimpy's own sample reader drops samples whenever step 0 is among them (it counts the zeros
of the step-number array as empty slots), so the samples are read through the C function itself,
which returns how many it wrote.
"""

from __future__ import annotations

import ctypes
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from vtol_cosim.errors import VtolCosimError
from vtol_cosim.ssp.xmlsafe import parse_xml_bytes

NANOSECONDS = 1_000_000_000
_REAL, _INTEGER = 0, 1  # libcosimc's cosim_variable_type
_OUTPUT = 2  # libcosimc's cosim_variable_causality
_NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}


class LibcosimError(VtolCosimError):
    """libcosim refused the SSP or the arguments, or failed while stepping (libcosim's own reason)."""


@dataclass(frozen=True)
class RecordedVariable:
    """One output recorded from libcosim: `column` is 'Component.variable'."""

    column: str
    slave: int
    reference: int
    type_code: int


def to_nanoseconds(seconds: float, what: str) -> int:
    """Seconds -> libcosim's integer nanoseconds; refuses values that are not a whole number of ns."""
    exact = seconds * NANOSECONDS
    ns = round(exact)
    if ns <= 0 or abs(ns - exact) > 1e-3:
        raise LibcosimError(f"{what} = {seconds!r} s is not a positive whole number of nanoseconds")
    return ns


def _last_error() -> str:
    from libcosimpy._internal import get_last_error_message

    return get_last_error_message()


def _sample_readers():
    from libcosimpy._internal import libcosimc

    lib = libcosimc()
    readers = {}
    for type_code, name, c_type in (
        (_REAL, "cosim_observer_slave_get_real_samples", ctypes.c_double),
        (_INTEGER, "cosim_observer_slave_get_integer_samples", ctypes.c_int),
    ):
        function = getattr(lib, name)
        function.restype = ctypes.c_int64
        function.argtypes = [
            ctypes.c_void_p,
            ctypes.c_int,
            ctypes.c_uint32,
            ctypes.c_int64,
            ctypes.c_size_t,
            ctypes.POINTER(c_type),
            ctypes.POINTER(ctypes.c_int64),
            ctypes.POINTER(ctypes.c_int64),
        ]
        readers[type_code] = (function, c_type)
    return readers


def load_execution(ssp_path: Path, step: float | None):
    """`CosimExecution.from_ssp_file`, with libcosim's reason in the error instead of an assert.

    libcosim logs at debug level by default; warnings (such as a parameter it could not apply)
    still reach stderr.
    """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)
    if not ssp_path.exists():
        raise LibcosimError(f"{ssp_path}: no such file or folder")
    if step is None and not has_osp_step(ssp_path):
        # libcosim would build an execution without an algorithm and crash on the first step
        raise LibcosimError(
            f"{ssp_path}: no step given and no osp:FixedStepAlgorithm in its DefaultExperiment"
        )
    try:
        if step is None:
            return CosimExecution.from_ssp_file(str(ssp_path))
        return CosimExecution.from_ssp_file(str(ssp_path), step_size=to_nanoseconds(step, "step"))
    except AssertionError:
        raise LibcosimError(f"{ssp_path}: libcosim cannot load it: {_last_error()}") from None


def has_osp_step(ssp_path: Path) -> bool:
    """Whether the SSD's DefaultExperiment carries the OSP fixed-step annotation libcosim reads."""
    if ssp_path.is_dir():
        text = (ssp_path / "SystemStructure.ssd").read_bytes()
    elif zipfile.is_zipfile(ssp_path):
        with zipfile.ZipFile(ssp_path) as archive:
            text = archive.read("SystemStructure.ssd")
    else:
        text = ssp_path.read_bytes()
    root = parse_xml_bytes(text, ssp_path)
    return bool(
        root.xpath(
            "ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
            "/osp:Algorithm/osp:FixedStepAlgorithm/@baseStepSize",
            namespaces=_NS,
        )
    )


def output_variables(execution, names: list[str] | None = None) -> list[RecordedVariable]:
    """The Real and Integer outputs of every slave (or the named 'Component.variable' ones)."""
    found = []
    for info in execution.slave_infos():
        component = info.name.decode()
        for variable in execution.slave_variables(info.index):
            if variable.causality == _OUTPUT and variable.type in (_REAL, _INTEGER):
                found.append(
                    RecordedVariable(
                        f"{component}.{variable.name.decode()}", info.index, variable.reference, variable.type
                    )
                )
    found.sort(key=lambda v: (v.slave, v.reference))
    if names is None:
        return found
    by_column = {v.column: v for v in found}
    unknown = [n for n in names if n not in by_column]
    if unknown:
        raise LibcosimError(f"no Real or Integer output {', '.join(unknown)} in the libcosim execution")
    return [by_column[n] for n in names]


def run_with_libcosim(
    ssp_path: str | Path,
    step: float | None,
    stop: float,
    *,
    variables: list[str] | None = None,
    chunk_steps: int = 1000,
) -> pd.DataFrame:
    """Simulate `ssp_path` (an .ssp archive or its folder) with libcosim from its start to `stop` [s].

    `step` [s] overrides the step of the SSD's OSP annotation (which then must exist when `step` is
    None). Returns one row per communication point, the initialised state first: column `time`
    [s], then 'Component.variable' for every Real and Integer output (or the named `variables`).
    """
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimObserver import CosimObserver

    execution = load_execution(Path(ssp_path), step)
    recorded = output_variables(execution, variables)
    observer = CosimObserver.create_time_series(buffer_size=chunk_steps + 1)
    if not execution.add_observer(observer):
        raise LibcosimError(f"cannot add a time-series observer: {_last_error()}")
    for variable in recorded:
        observer.start_time_series(variable.slave, variable.reference, CosimVariableType(variable.type_code))
    read_chunk = _ChunkReader(observer, recorded)

    start_ns = execution.status().current_time
    _advance(execution, 1, ssp_path)  # initialises, and shows the step libcosim takes
    step_ns = execution.status().current_time - start_ns
    total_steps, remainder = divmod(to_nanoseconds(stop, "stop") - start_ns, step_ns)
    if total_steps < 1 or remainder:
        raise LibcosimError(
            f"stop = {stop!r} s is not a step of {step_ns / NANOSECONDS!r} s after "
            f"the start {start_ns / NANOSECONDS!r} s"
        )
    read_chunk(0, 1)
    done = 1
    while done < total_steps:
        count = min(chunk_steps, total_steps - done)
        _advance(execution, count, ssp_path)
        read_chunk(done + 1, done + count)
        done += count
    return read_chunk.frame(start_ns, step_ns)


def _advance(execution, steps: int, ssp_path: str | Path) -> None:
    before = execution.status().current_time
    if not execution.step(steps):
        raise LibcosimError(
            f"{ssp_path}: libcosim failed stepping from t = {before / NANOSECONDS:g} s: {_last_error()}"
        )


class _ChunkReader:
    """Copies the samples of steps first..last of every recorded variable out of the observer."""

    def __init__(self, observer, recorded: list[RecordedVariable]) -> None:
        self._observer = ctypes.cast(observer.ptr(), ctypes.c_void_p)
        self._recorded = recorded
        self._readers = _sample_readers()
        self._chunks: dict[str, list[np.ndarray]] = {v.column: [] for v in recorded}
        self._steps: list[np.ndarray] = []

    def __call__(self, first: int, last: int) -> None:
        samples = last - first + 1
        steps = (ctypes.c_int64 * samples)()
        times = (ctypes.c_int64 * samples)()
        for variable in self._recorded:
            function, c_type = self._readers[variable.type_code]
            values = (c_type * samples)()
            got = function(
                self._observer, variable.slave, variable.reference, first, samples, values, steps, times
            )
            if got != samples or steps[0] != first:
                raise LibcosimError(
                    f"{variable.column}: libcosim returned {got} of {samples} samples "
                    f"from step {first} (an osp:StepSizeHint makes a component skip steps)"
                )
            self._chunks[variable.column].append(np.ctypeslib.as_array(values).copy())
        self._steps.append(np.arange(first, last + 1))

    def frame(self, start_ns: int, step_ns: int) -> pd.DataFrame:
        """time = start + n*step (libcosim's own clock, in integer ns), then the recorded columns."""
        steps = np.concatenate(self._steps)
        columns = {"time": (start_ns + steps * step_ns) / NANOSECONDS}
        columns.update({name: np.concatenate(chunks) for name, chunks in self._chunks.items()})
        return pd.DataFrame(columns)
