"""A process that flew our pythonfmu FMUs exits without touching freed memory (pythonfmu_binary.py).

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

import pytest

pytestmark = [
    pytest.mark.skipif(
        not sys.platform.startswith("linux") or shutil.which("valgrind") is None,
        reason="needs Linux and valgrind",
    ),
    pytest.mark.slow,
]

FLIGHT = """
import sys
from vtol_cosim.api import ScenarioSpec, run_scenario
run_scenario(ScenarioSpec(sys.argv[1], stop_time=0.05))  # out_dir None: nothing written
print("flown")
"""


def memcheck_errors(log: str) -> list[str]:
    """The error reports of a memcheck log (each a block of lines after a blank `==pid==` line)."""
    blocks = re.split(r"^==\d+== *\n", log, flags=re.MULTILINE)
    return [b for b in blocks if re.match(r"==\d+== (Invalid|Mismatched|Source and destination)", b)]


def test_a_flight_exits_without_touching_freed_memory_in_an_fmu_binary(scenario_archive, tmp_path):
    log = tmp_path / "memcheck.txt"
    command = ["valgrind", "--tool=memcheck", f"--log-file={log}", "--num-callers=12"]
    env = {**os.environ, "PYTHONMALLOC": "malloc"}  # every Python object a malloc block memcheck follows
    done = subprocess.run(
        [*command, sys.executable, "-c", FLIGHT, str(scenario_archive("calm"))],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0 and "flown" in done.stdout, done.stderr[-2000:]
    text = log.read_text()
    assert "ERROR SUMMARY" in text  # memcheck ran to the end of the process
    in_fmu = [e for e in memcheck_errors(text) if "/binaries/" in e]
    assert not in_fmu, in_fmu[0]
