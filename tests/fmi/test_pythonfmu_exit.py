"""A process that ran our pythonfmu FMUs exits without touching freed memory (vtol_fmi/host_exit.py):
our master's flight, `fmpy simulate` alone and a C host.

pythonfmu's binary, left to itself, resets its static interpreter state at exit after the C++
static destructors have freed it, and so writes into a block on glibc's free lists: the
"corrupted double-linked list" abort seen now and then at the end of runs and test sessions,
whenever the heap's layout made a later unlink meet it. Memcheck sees the access every time,
whatever the layout; so the flight runs under valgrind and no error may lie in an FMU's binary.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from interop.test_native_host import embedded_python_env, run_host, run_host3

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pythonfmu's Linux binary")
needs_valgrind = pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")

FLIGHT = """
import sys
from vtol_cosim.api import ScenarioSpec, run_scenario
run_scenario(ScenarioSpec(sys.argv[1], stop_time=0.05))  # out_dir None: nothing written
print("flown")
"""


def memcheck_errors(log: str) -> list[str]:
    """The error reports of a memcheck log (each a block of lines after a blank `==pid==` line)."""
    blocks = re.split(r"^==\d+== *\n", log, flags=re.MULTILINE)
    report = r"(==\d+== Thread \d+:\n)?==\d+== (Invalid|Mismatched|Source and destination)"
    return [b for b in blocks if re.match(report, b)]


def memcheck(command: list[str], log) -> tuple[str, ...]:
    """`command` prefixed to run under memcheck, logging to `log`."""
    return ("valgrind", "--tool=memcheck", f"--log-file={log}", "--num-callers=12", *command)


def assert_no_error_in_an_fmu_binary(log: Path) -> None:
    """No memcheck report (of a log that ran to the end) whose stack passes an FMU binary."""
    text = log.read_text()
    assert "ERROR SUMMARY" in text  # memcheck ran to the end of the process
    in_fmu = [e for e in memcheck_errors(text) if "/binaries/" in e]
    assert not in_fmu, in_fmu[0]


def under_memcheck(command: list[str], log: Path) -> subprocess.CompletedProcess:
    """`command` run to its end under memcheck, every Python object a malloc block it follows."""
    return subprocess.run(
        memcheck(command, log), capture_output=True, text=True, env=MALLOC_ONLY, timeout=600, check=False
    )


MALLOC_ONLY = {**os.environ, "PYTHONMALLOC": "malloc"}  # every Python object a block memcheck follows


@needs_valgrind
@pytest.mark.slow
def test_a_flight_exits_without_touching_freed_memory_in_an_fmu_binary(scenario_archive, tmp_path):
    log = tmp_path / "memcheck.txt"
    done = under_memcheck([sys.executable, "-c", FLIGHT, str(scenario_archive("calm"))], log)
    assert done.returncode == 0 and "flown" in done.stdout, done.stderr[-2000:]
    assert_no_error_in_an_fmu_binary(log)


PLAIN_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" name="plain" version="1.0">
  <ssd:System name="plain">
    <ssd:Elements>
      <ssd:Component name="Counter" source="resources/PlainCounter.fmu"
          type="application/x-fmu-sharedlibrary">
        <ssd:Connectors><ssd:Connector name="count" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.05"/>
</ssd:SystemStructureDescription>
"""


@needs_valgrind
@pytest.mark.slow
def test_our_master_keeps_other_peoples_pythonfmu_fmus_from_touching_freed_memory(toys, tmp_path):
    """An FMU made with pythonfmu alone (interop_fmus/plain_counter.py) carries no way around the
    exit-time defect: our master resets its binary's state after instantiating it (slave.py)."""
    system = tmp_path / "plain"
    (system / "resources").mkdir(parents=True)
    (system / "SystemStructure.ssd").write_text(PLAIN_SSD)
    shutil.copy(toys["PlainCounter"], system / "resources")
    log = tmp_path / "memcheck.txt"
    done = under_memcheck([sys.executable, "-c", FLIGHT, str(system)], log)
    assert done.returncode == 0 and "flown" in done.stdout, done.stderr[-2000:]
    assert_no_error_in_an_fmu_binary(log)


@needs_valgrind
@pytest.mark.slow
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmpy_simulate_alone_exits_without_touching_freed_memory(fmu_path, fmu3_path, fmi_version, tmp_path):
    """The fmpy command line, with nothing of our master in the process: the FMU itself keeps its
    binary's exit sequence from writing into freed memory (it did, every time, before)."""
    fmu = (fmu_path if fmi_version == 2 else fmu3_path)("Wind")
    log = tmp_path / "memcheck.txt"
    fmpy = [str(Path(sys.executable).with_name("fmpy")), "simulate", str(fmu), "--stop-time", "0.1"]
    done = under_memcheck([*fmpy, "--output-file", str(tmp_path / "out.csv")], log)
    assert done.returncode == 0, done.stderr[-2000:]
    assert_no_error_in_an_fmu_binary(log)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc for the C host")
@needs_valgrind
@pytest.mark.slow
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_a_c_host_exits_without_touching_freed_memory(
    c_host, c_host3, fmu_path, fmu3_path, fmi_version, tmp_path
):
    """A host with no Python of its own, whose interpreter the binary starts and, at exit, finalises:
    before, memcheck found the invalid access with both versions, and the FMI 2.0 Wind aborted this
    host every time outside valgrind too, with a full environment."""
    log, wind = tmp_path / "memcheck.txt", tmp_path / "wind"
    env = {**embedded_python_env(), "PYTHONMALLOC": "malloc"}
    if fmi_version == 2:
        done = run_host(c_host, fmu_path("Wind"), wind, 10, 0.01, {}, [], env, memcheck([], log))
    else:
        done = run_host3(c_host3, fmu3_path("Wind"), wind, 10, 0.01, env, memcheck([], log))
    assert done.returncode == 0, done.stderr[-2000:]
    assert_no_error_in_an_fmu_binary(log)


REPEATED_FLIGHTS = """
import sys
from vtol_cosim.api import ScenarioSpec, run_scenario


def mapped_fmu_binaries():
    lines = open("/proc/self/maps").read().splitlines()
    return len({line.split()[4] for line in lines if "/binaries/" in line or line.endswith("(deleted)")})


for _ in range(3):
    run_scenario(ScenarioSpec(sys.argv[1], stop_time=0.05))
    print(mapped_fmu_binaries())
"""


def test_a_process_flying_again_and_again_keeps_no_earlier_flights_binaries(scenario_archive):
    """Each flight unpacks its FMUs afresh: in a Python host the way around pins no library, so the
    binaries mapped after the third flight are those after the first (it kept five more a flight when
    it pinned them all)."""
    done = subprocess.run(
        [sys.executable, "-c", REPEATED_FLIGHTS, str(scenario_archive("calm"))],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    first, second, third = (int(line) for line in done.stdout.split())
    assert first >= 1 and first == second == third
