"""Campaigns on a cluster a lab already runs: batch job scripts (checked, never submitted), a plain
`dask scheduler` / `dask worker` pair, and a worker killed mid-campaign. Loopback only: every
process listens on 127.0.0.1, dashboards off.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from vtol_cosim.campaign.cluster import main, worker_job_script
from vtol_cosim.campaign.dask_worker import PLUGIN_NAME
from vtol_cosim.campaign.run import prepare_campaign, run_campaign
from vtol_cosim.campaign.runner import DaskCluster, LocalPool
from vtol_cosim.errors import ConfigurationError

LOOPBACK = (
    "--host",
    "127.0.0.1",
    "--no-dashboard",
    "--dashboard-address",
    "127.0.0.1:0",
)  # its HTTP server too


def _script_lines(script: str, directive: str) -> tuple[list[str], list[str], str]:
    """The script's directives, its `export` lines and its one command."""
    lines = script.splitlines()
    assert lines[0] == "#!/usr/bin/env bash"
    body = [line for line in lines[1:] if line.strip() and not line.startswith("#")]
    exports = [line for line in body if line.startswith("export ")]
    (command,) = [line for line in body if line not in exports]
    return [line for line in lines if line.startswith(directive)], exports, command


@pytest.mark.parametrize(
    ("system", "directive", "expected"),
    [
        ("slurm", "#SBATCH", ["#SBATCH --cpus-per-task=4", "#SBATCH --mem=8G", "#SBATCH -t 02:00:00",
                              "#SBATCH -p compute", "#SBATCH -A lab7"]),
        ("pbs", "#PBS", ["#PBS -l select=1:ncpus=4:mem=7630MB", "#PBS -l walltime=02:00:00",
                         "#PBS -q compute", "#PBS -A lab7"]),
    ],
)  # fmt: skip
def test_a_job_script_is_bash_that_runs_one_worker_of_cores_threads(system, directive, expected, tmp_path):
    script = worker_job_script(
        system, "tcp://127.0.0.1:8786", cores=4, memory="8GB", walltime="02:00:00", queue="compute",
        account="lab7", python="/opt/vtol/bin/python",
    )  # fmt: skip
    path = tmp_path / "worker.sh"
    path.write_text(script)
    subprocess.run(["bash", "-n", str(path)], check=True)  # the batch system runs it with bash
    directives, exports, command = _script_lines(script, directive)
    assert set(expected) <= set(directives)
    assert exports == ["export DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False"]  # WORKER_ENVIRONMENT
    job_id = {"slurm": "${SLURM_JOB_ID}", "pbs": "${PBS_JOBID}"}[system]
    assert command.startswith("/opt/vtol/bin/python -m distributed.cli.dask_worker tcp://127.0.0.1:8786 ")
    assert f"--name vtol-campaign-{job_id} " in command  # one name per job: a scheduler takes each once
    assert "--nthreads 4 " in command and "--death-timeout 60" in command


def test_bad_job_script_requests_are_one_line_and_exit_2(capsys):
    assert main(["slurm", "--scheduler", "127.0.0.1:8786"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    with pytest.raises(ConfigurationError, match="unknown batch system 'lsf'"):
        worker_job_script("lsf", "tcp://127.0.0.1:8786", cores=1, memory="1GB", walltime="00:10:00")
    with pytest.raises(ConfigurationError, match="--cores 0"):
        worker_job_script("pbs", "tcp://127.0.0.1:8786", cores=0, memory="1GB", walltime="00:10:00")
    assert main(["pbs", "--scheduler", "tcp://127.0.0.1:8786", "--cores", "2"]) == 0
    assert "--nthreads 2" in capsys.readouterr().out


def _start(argv: list[str], log: Path, env: dict[str, str] | None = None) -> subprocess.Popen:
    """A process in a session of its own (killed with its group), its output in `log`."""
    with open(log, "wb") as out:
        return subprocess.Popen(
            argv,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, **(env or {})},
        )


def _kill(process: subprocess.Popen) -> None:
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    process.wait()


@pytest.fixture
def plain_cluster(tmp_path) -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """`dask scheduler` with the recipe's preload, one plain `dask worker` (one thread) and one
    worker started by a SLURM job script run by bash as the batch system would (its directives are
    comments): the scheduler's address and the processes (the job's last)."""
    file = tmp_path / "scheduler.json"
    python = sys.executable
    processes = [
        _start([python, "-m", "distributed.cli.dask_scheduler", "--port", "0", "--scheduler-file", str(file),
                "--preload", "vtol_cosim.campaign.dask_worker", *LOOPBACK], tmp_path / "scheduler.log"),
    ]  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        processes.append(
            _start(
                [
                    python,
                    "-m",
                    "distributed.cli.dask_worker",
                    address,
                    "--nthreads",
                    "1",
                    "--name",
                    "plain",
                    *LOOPBACK,
                ],
                tmp_path / "plain.log",
            )  # fmt: skip
        )
        script = worker_job_script(
            "slurm", address, cores=1, memory="2GB", walltime="00:10:00", worker_args=LOOPBACK
        )
        processes.append(_start(["bash", "-c", script], tmp_path / "job.log", {"SLURM_JOB_ID": "7"}))
        yield address, processes
    finally:
        for process in reversed(processes):
            _kill(process)


@pytest.mark.slow
def test_a_worker_killed_mid_campaign_costs_only_its_flight(plain_cluster, scenario_archive, tmp_path):
    """SIGKILL the job (its shell, nanny and worker) while its worker holds a flight: the scheduler
    gives that flight to the other worker; every row is there, equal to the rows of local workers.
    Flights of 60 s (about 0.4 s each): the job's worker still holds one after the first row is
    written (flights of 10 s, 0.07 s each, could all end between two looks)."""
    import dask
    from distributed import Client

    address, processes = plain_cluster
    job = processes[-1]
    prepared = prepare_campaign(scenario_archive("simultaneous"), 8, stop_time=60.0)
    with Client(address, timeout=30, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=60)
        names = {info["name"]: worker for worker, info in client.scheduler_info()["workers"].items()}
        assert set(names) == {"plain", "vtol-campaign-7"}
        profiling = client.run(dask.config.get, "distributed.worker.profile.enabled")
        assert profiling == {names["plain"]: True, names["vtol-campaign-7"]: False}  # the job's export
        preloaded = client.run(lambda dask_worker: PLUGIN_NAME in dask_worker.plugins)
        assert preloaded == {names["plain"]: True, names["vtol-campaign-7"]: True}  # before any campaign
        assert _listening(processes) and all(ip == "127.0.0.1" for ip in _listening(processes))
        lost: list[str] = []

        def kill_when_flying() -> None:
            """Once a flight has finished (its row written), kill the job while its worker holds one."""
            job_worker = names["vtol-campaign-7"]
            parts = tmp_path / "dask" / "runs.parts"
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                held = client.processing(workers=[job_worker]).get(job_worker, [])
                if held and parts.is_dir() and any(parts.glob("*.parquet")):
                    lost.extend(held)
                    os.killpg(job.pid, signal.SIGKILL)
                    return
                time.sleep(0.02)

        killer = threading.Thread(target=kill_when_flying)
        killer.start()
        backend = DaskCluster(address)
        try:
            on_dask = run_campaign(prepared, tmp_path / "dask", backend, say=lambda _: None, plots=False)
        finally:
            backend.close()
            killer.join()
    assert lost, "the job's worker was never seen holding a flight"
    assert job.poll() is not None  # the job is gone
    assert on_dask.counts == {"ok": 8, "failed": 0, "crashed": 0, "timeout": 0}
    lost_ids = {key.split("-")[2] for key in lost}
    assert lost_ids <= set(on_dask.table["run_id"].to_pylist())
    local = run_campaign(prepared, tmp_path / "local", LocalPool(2), say=lambda _: None, plots=False)
    assert on_dask.table.drop(["wall_time"]).equals(local.table.drop(["wall_time"]))


def _listening(processes: list[subprocess.Popen]) -> list[str]:
    """The addresses that these processes and their descendants listen on."""
    import psutil

    found = []
    for process in processes:
        root = psutil.Process(process.pid)
        for each in [root, *root.children(recursive=True)]:
            found += [c.laddr.ip for c in each.net_connections("tcp") if c.status == psutil.CONN_LISTEN]
    return found
