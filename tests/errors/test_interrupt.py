"""Ctrl-C (SIGINT) and SIGTERM in the middle of a run, sent to the real command in a subprocess.

The run stops at the next communication point: exit code 130 (143 for SIGTERM), one line on
stderr, no traceback, results.csv complete up to the interruption, summary.json saying so, and
no temporary folder left (the subprocess gets a private TMPDIR, which must be empty afterwards).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)

STEP = 0.001  # [s]: a 10 000 s flight of three toy FMUs at this step takes minutes: it is always interrupted
ROWS_BEFORE_SIGNAL = 2500  # results.csv is written in blocks of 1024 rows: wait for two blocks


def wait_for_rows(path, process, rows: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        if path.exists() and path.read_bytes().count(b"\n") > rows:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} did not reach {rows} rows in {timeout} s")


@pytest.mark.parametrize(
    "signal_number, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"]
)
def test_a_signal_mid_run_stops_it_cleanly(signal_number, code, workspace):  # noqa: F811
    tmp = workspace.root / "tmp"
    tmp.mkdir()
    command = [
        sys.executable,
        "-m",
        "vtol_cosim.cli",
        *workspace.run(workspace.system(), "--stop", "1e4", "--step", str(STEP)),
    ]
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "TMPDIR": str(tmp)},
    )
    try:
        wait_for_rows(workspace.out / "results.csv", process, ROWS_BEFORE_SIGNAL)
        assert any(tmp.iterdir())  # the FMUs are unpacked there while they run
        process.send_signal(signal_number)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    name = signal.Signals(signal_number).name
    assert process.returncode == code, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert err.startswith(f"vtol-cosim: interrupted by {name} at t = "), err
    assert list(tmp.iterdir()) == []  # every temporary folder removed
    csv = pd.read_csv(workspace.out / "results.csv")
    assert csv.notna().all().all()  # every row complete
    n = len(csv) - 1
    assert n > ROWS_BEFORE_SIGNAL and csv["time"].iloc[-1] == pytest.approx(n * STEP, abs=1e-9)
    assert np.allclose(np.diff(csv["time"]), STEP, rtol=0, atol=1e-9)  # no step lost
    interrupted_at = float(err.split("at t = ")[1].split(" s")[0])
    assert interrupted_at == pytest.approx(csv["time"].iloc[-1], abs=1e-6)  # the CSV ends where it stopped
    summary = json.loads((workspace.out / "summary.json").read_text())
    assert summary["type"] == "Interrupted" and summary["failure"] == err.strip().removeprefix("vtol-cosim: ")
