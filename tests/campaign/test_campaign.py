"""Campaigns end to end: local worker processes, a real Dask cluster on loopback, resume, failures.

The five FMUs are built from the current sources and packed into archives in a temporary folder.
The main campaign is 2 seeds x W20 light/severe, stopped at 210 s so the release at 200 s is in
it (four flights of about 2 s each); the others are a few seconds long.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, gain, integrator, write_system
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.campaign.cli import register
from vtol_cosim.campaign.run import prepare_campaign
from vtol_cosim.campaign.runner import DaskCluster
from vtol_cosim.campaign.spec import flight_seed
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.plan.checks import Override

W20 = ("7.72", "23.2")
# Same tolerance as tests/study/test_system.py: the study's "approximately 1.6 m", one realisation per seed.
EXCURSION_TOLERANCE = 0.20


def campaign(*argv: str) -> int:
    """`vtol-cosim campaign ...` through a parser built with `register`, as the main command will."""
    parser = argparse.ArgumentParser(prog="vtol-cosim")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["campaign", *argv])
    return args.handler(args)


def figures(frame: pd.DataFrame) -> pd.DataFrame:
    """Every column but the wall clock, rows in run-id order."""
    return frame.drop(columns="wall_time").sort_values("run_id").reset_index(drop=True)


@pytest.fixture(scope="module")
def archives(scenario_archive) -> dict[str, Path]:
    return {name: scenario_archive(name) for name in ("simultaneous", "staggered")}


def w20_campaign(archive: Path, out: Path, *where: str) -> list[str]:
    return [str(archive), "--runs", "2", "--vary", f"Wind.W20={','.join(W20)}", "--stop", "210",
            "--out", str(out), *where]  # fmt: skip


@pytest.fixture(scope="module")
def local_run(archives, tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    assert campaign(*w20_campaign(archives["simultaneous"], out, "--workers", "2")) == 0
    return out, pd.read_parquet(out / "runs.parquet")


@pytest.mark.slow
def test_local_campaign_rows_seeds_and_the_studys_release(local_run):
    _, runs = local_run
    assert len(runs) == 4 and set(runs["status"]) == {"ok"} and runs["error"].isna().all()
    assert sorted(runs["Wind.W20"].unique()) == [7.72, 23.2]
    for w20 in (7.72, 23.2):
        flown = runs[runs["Wind.W20"] == w20].sort_values("seed_index")
        assert list(flown["seed"]) == [flight_seed(0, 0), flight_seed(0, 1)]
    assert runs["run_id"].is_unique and runs["run_id"].str.fullmatch("[0-9a-f]{16}").all()
    # Table 1 and Fig. 6: both stores at 200 s, 40.47 -> 32.47 kg, about 1.6 m of excursion
    assert (runs["release1_time"] == 200.0).all() and runs["release2_time"].isna().all()
    assert runs["release1_mass_before"].tolist() == pytest.approx([40.47] * 4, abs=1e-9)
    assert runs["release1_mass_after"].tolist() == pytest.approx([32.47] * 4, abs=1e-9)
    light = runs[runs["Wind.W20"] == 7.72]
    assert light["release1_excursion"].tolist() == pytest.approx([1.6, 1.6], rel=EXCURSION_TOLERANCE)


@pytest.mark.slow
def test_severe_turbulence_shakes_the_same_seed_harder(local_run):
    """Common random numbers: a seed flies the same white noise at every W20, and the Dryden
    gusts scale with sigma = 0.1 W20, so at 3x the W20 each seed must roll and stray more."""
    _, runs = local_run
    by_seed = runs.pivot(index="seed_index", columns="Wind.W20")
    for figure in ("peak_roll", "peak_pitch", "tracking_rmse", "release1_noise_before"):
        assert (by_seed[figure][23.2] > by_seed[figure][7.72]).all(), figure


@pytest.mark.slow
def test_a_campaign_flight_is_the_single_run_with_that_seed(local_run, archives):
    """Exactly (bit for bit) what `vtol-cosim run --seed s --set Wind.W20=...` computes."""
    _, runs = local_run
    row = runs[(runs["Wind.W20"] == 23.2) & (runs["seed_index"] == 1)].iloc[0]
    single = run_scenario(
        ScenarioSpec(
            archives["simultaneous"],
            stop_time=210.0,
            seed=int(row["seed"]),
            overrides=(Override("Wind", "W20", "23.2"),),
        )
    ).summary
    (release,) = single.releases
    assert (row["tracking_rmse"], row["peak_roll"], row["altitude_rmse"]) == (
        single.tracking_rmse,
        single.peak_roll,
        single.altitude_rmse,
    )
    assert (row["release1_excursion"], row["release1_recovery_time"]) == (
        release.excursion,
        release.recovery_time,
    )


@pytest.mark.slow
def test_campaign_plots_and_files(local_run):
    out, _ = local_run
    for name in ("excursion_by_release.png", "excursion_vs_Wind.W20.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (out / "runs.parts").exists()  # compacted into runs.parquet
    assert pq.read_schema(out / "runs.parquet").field("Wind.W20").metadata[b"unit"] == b"m/s"


@pytest.mark.slow
def test_dask_cluster_gives_identical_figures(local_run, archives, tmp_path):
    """A real cluster on loopback: two worker processes of one thread; same rows, exactly."""
    from distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        out = tmp_path / "dask"
        argv = w20_campaign(archives["simultaneous"], out, "--scheduler", cluster.scheduler_address)
        assert campaign(*argv) == 0
    pd.testing.assert_frame_equal(figures(pd.read_parquet(out / "runs.parquet")), figures(local_run[1]))


def _flight_pids(dask_worker) -> list[int]:
    """The flight processes a Dask worker's plugin holds, fresh and idle (run on the worker)."""
    from vtol_cosim.campaign.dask_worker import PLUGIN_NAME

    plugin = dask_worker.plugins[PLUGIN_NAME]
    hosts = plugin._fresh + [host for idle in plugin._idle.values() for host in idle]
    return sorted(host.pid for host in hosts)


@pytest.mark.slow
def test_a_preloaded_scheduler_has_flight_processes_waiting_that_campaigns_keep(archives, tmp_path):
    """`dask scheduler --preload vtol_cosim.campaign.dask_worker`: every worker starts its flight
    process as it joins, before any campaign; two campaigns fly in those very processes (the
    registration of the second changes nothing: idempotent), the second one's FMU instances reset
    from the first's, and both give the same rows."""
    from distributed import Client, LocalCluster

    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
            scheduler_kwargs={"preload": ["vtol_cosim.campaign.dask_worker"]},
        ) as cluster,
        Client(cluster.scheduler_address, set_as_default=False) as client,
    ):  # fmt: skip
        waiting = client.run(_flight_pids)
        assert [len(pids) for pids in waiting.values()] == [1, 1] and None not in sum(waiting.values(), [])
        tables = []
        for name in ("first", "second"):
            argv = [str(archives["simultaneous"]), "--runs", "4", "--stop", "3",
                    "--out", str(tmp_path / name), "--scheduler", cluster.scheduler_address]  # fmt: skip
            assert campaign(*argv) == 0
            assert client.run(_flight_pids) == waiting
            tables.append(figures(pd.read_parquet(tmp_path / name / "runs.parquet")))
    pd.testing.assert_frame_equal(tables[0], tables[1])


def test_the_flight_process_preload_is_the_schedulers_only():
    """On a worker it would be replaced at the first campaign: refused in one line naming the fix."""
    import asyncio

    from distributed import Worker
    from vtol_cosim.campaign.dask_worker import dask_setup

    worker = Worker.__new__(Worker)  # what a worker's preload is given; nothing of it is used
    with pytest.raises(ConfigurationError, match="a scheduler's preload .*not a Worker's") as error:
        asyncio.run(dask_setup(worker))
    assert "\n" not in str(error.value)


@pytest.mark.slow
def test_a_failing_flight_is_a_row_and_release_timing_is_swept(archives, tmp_path, capsys):
    """Trajectory.circle_start_time = 1 s, before the take-off ends (a condition between parameters,
    which the FMU's bounds cannot state), makes the Trajectory refuse to initialise: two failed
    rows, two flown. The right store goes at 3 s or 4 s (during take-off); the left one after the
    stop time."""
    out = tmp_path / "sweep"
    argv = [str(archives["staggered"]), "--runs", "1", "--stop", "6", "--out", str(out), "--workers", "2",
            "--vary", "PayloadRelease.t_release_right=3,4",
            "--vary", "Trajectory.circle_start_time=180,1"]  # fmt: skip
    assert campaign(*argv) == 0
    assert "2 ok, 2 failed, 0 crashed" in capsys.readouterr().out
    runs = pd.read_parquet(out / "runs.parquet")
    failed = runs[runs["status"] == "failed"]
    assert sorted(failed["Trajectory.circle_start_time"]) == [1.0, 1.0]
    assert failed["error"].str.contains("Trajectory: fmi2ExitInitializationMode").all()
    assert failed["error"].str.contains("circle_start_time").all()
    assert failed["tracking_rmse"].isna().all()
    flown = runs[runs["status"] == "ok"]
    assert (flown["release1_time"] == flown["PayloadRelease.t_release_right"]).all()
    assert (flown["release1_stores"] == "t_release_right").all() and flown["release2_time"].isna().all()
    assert flown["release1_mass_after"].tolist() == pytest.approx([36.47, 36.47], abs=1e-9)  # Table 1
    assert (out / "excursion_vs_PayloadRelease.t_release_right.png").exists()
    assert campaign(*argv) == 0  # failed flights are final: nothing to fly again
    assert "4 of 4 flights already done" in capsys.readouterr().out


@pytest.mark.slow
def test_a_killed_campaign_resumes_with_only_the_missing_flights(archives, tmp_path, capsys):
    """SIGKILL the whole command mid-way: the flights finished before are kept, the rest flown; the
    rows are those of the campaign flown without a kill."""
    out = tmp_path / "killed"
    argv = [
        str(archives["simultaneous"]),
        "--runs",
        "10",
        "--stop",
        "10",
        "--workers",
        "1",
        "--out",
        str(out),
    ]
    script = (
        "import argparse, sys\nfrom vtol_cosim.campaign.cli import register\n"
        "p = argparse.ArgumentParser(); register(p.add_subparsers(dest='c'))\n"
        "a = p.parse_args(sys.argv[1:]); sys.exit(a.handler(a))\n"
    )
    process = subprocess.Popen(
        [sys.executable, "-c", script, "campaign", *argv],
        stdout=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 60
    while len(list((out / "runs.parts").glob("*.parquet"))) < 3 and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    kept = {p.stem for p in (out / "runs.parts").glob("*.parquet")}
    assert 3 <= len(kept) < 10, "killed too late to test resuming"
    assert campaign(*argv) == 0
    said = capsys.readouterr().out
    assert f"{len(kept)} of 10 flights already done" in said
    assert f"flew {10 - len(kept)} flights" in said
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == 10 and set(runs["status"]) == {"ok"}
    assert sorted(runs["seed"]) == sorted(flight_seed(0, i) for i in range(10))
    # exact: the rows of the same campaign flown in one go
    whole = tmp_path / "whole"
    assert campaign(*argv[:-1], str(whole)) == 0
    pd.testing.assert_frame_equal(figures(runs), figures(pd.read_parquet(whole / "runs.parquet")))


def test_bad_input_is_one_line_before_any_flight(archives, tmp_path, toy_fmu_dir):  # noqa: F811
    archive = str(archives["simultaneous"])

    def error_of(*argv: str) -> str:
        with pytest.raises(ConfigurationError) as error:
            campaign(archive, "--runs", "1", "--out", str(tmp_path / "bad"), *argv)
        assert "\n" not in str(error.value)
        return str(error.value)

    assert error_of("--vary", "Wind.W2=1,2") == "--vary Wind.W2: Wind has no parameter 'W2'"
    assert error_of("--vary", "Wing.W20=1").startswith("--vary Wing.W20: no component 'Wing' (components:")
    assert error_of("--vary", "Plant.x=1") == "--vary Plant.x: Plant has no parameter 'x'"  # an output
    assert error_of("--vary", "Wind.W20=calm").startswith("--vary Wind.W20: bad value:")
    assert error_of("--workers", "0") == "--workers 0: must be at least 1"
    assert "expected PROTOCOL://HOST:PORT" in error_of("--scheduler", "127.0.0.1:8786")
    assert "expected PROTOCOL://HOST:PORT" in error_of("--scheduler", "tcp://127.0.0.1")
    assert not (tmp_path / "bad").exists()
    toy = write_system(
        tmp_path / "toy", [gain(k=-1.0), integrator(x0=1.0)], [Link("I.x", "G.u"), Link("G.y", "I.u")],
        stop=1.0, step=0.1, fmu_dir=toy_fmu_dir,
    )  # fmt: skip
    with pytest.raises(ConfigurationError, match="not a flight: no component Plant, Trajectory"):
        prepare_campaign(toy, 1)


def test_an_unreachable_scheduler_or_an_empty_cluster_is_one_line():
    with pytest.raises(ConfigurationError) as error:
        DaskCluster("tcp://127.0.0.1:9", timeout=1.0)
    assert str(error.value).startswith("--scheduler tcp://127.0.0.1:9: cannot connect:")
    assert "\n" not in str(error.value)
    from distributed import LocalCluster

    with (
        LocalCluster(n_workers=0, host="127.0.0.1", dashboard_address=None) as cluster,
        pytest.raises(ConfigurationError, match="the cluster has no workers"),
    ):
        DaskCluster(cluster.scheduler_address)


@pytest.mark.slow
def test_another_campaign_in_the_same_folder_is_refused(local_run, archives):
    out, _ = local_run
    with pytest.raises(
        ConfigurationError, match="holds another campaign .*Controller.Kp_t.*use another --out"
    ):
        campaign(str(archives["simultaneous"]), "--runs", "1", "--vary", "Controller.Kp_t=25",
                 "--stop", "210", "--out", str(out))  # fmt: skip


def test_resuming_with_a_rebuilt_archive_warns(archives, tmp_path, capsys):
    """The run ids cover the scenario's name or path, not the model: a changed archive is said."""
    archive = tmp_path / "mine.ssp"
    shutil.copy(archives["simultaneous"], archive)
    argv = [str(archive), "--runs", "1", "--stop", "2", "--workers", "1", "--out", str(tmp_path / "out")]
    assert campaign(*argv) == 0
    assert campaign(*argv) == 0
    assert "warning" not in capsys.readouterr().out
    shutil.copy(archives["staggered"], archive)
    assert campaign(*argv) == 0
    assert f"warning: {archive} changed since the last command" in capsys.readouterr().out
