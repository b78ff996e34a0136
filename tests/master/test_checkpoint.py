"""Checkpoints: a flight continued from one is the uninterrupted flight, bit for bit; bad ones are refused.

The flights are 30 s long with the stores released at 8 s (right) and 20 s (left), so that one
release lies before the checkpoint at 12 s and one after it; Dryden turbulence is on (seed 7).
The reference is always the same flight flown from 0 without a checkpoint.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, gain, integrator, write_system
from vtol_cosim import __version__
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.errors import EXIT_BAD_INPUT, ConfigurationError
from vtol_cosim.master import checkpoint, checkpoint_file
from vtol_cosim.master.checkpoint_file import MAGIC, read_checkpoint
from vtol_cosim.master.slave import Slave
from vtol_cosim.plan.checks import Override
from vtol_cosim.session import Session

STOP, AT = 30.0, 12.0
RELEASES = (
    Override("PayloadRelease", "t_release_right", 8.0),
    Override("PayloadRelease", "t_release_left", 20.0),
)
VARYING = ("wall_time", "real_time_factor")  # the only summary fields that may differ


def _spec(archive: Path, out: Path | None, *extra: Override, **options) -> ScenarioSpec:
    releases = {(o.component, o.parameter): o for o in (*RELEASES, *extra)}
    options.setdefault("seed", 7)
    return ScenarioSpec(archive, out_dir=out, stop_time=STOP, overrides=tuple(releases.values()), **options)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.array_equal(a.view(np.uint64), b.view(np.uint64)))


def _summary(folder: Path) -> dict:
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    return {k: v for k, v in summary.items() if k not in VARYING}


@pytest.fixture(scope="module")
def archive(scenario_archive) -> Path:
    return scenario_archive("simultaneous")


@pytest.fixture(scope="module")
def flown(archive, tmp_path_factory):
    """The uninterrupted flight, and the same flight with a checkpoint at 12 s (its file)."""
    folder = tmp_path_factory.mktemp("flown")
    whole = run_scenario(_spec(archive, folder / "whole", processes=1))
    saved = folder / "at12.vck"
    with_checkpoint = run_scenario(_spec(archive, folder / "saving", checkpoints=((AT, saved),)))
    return folder, whole, with_checkpoint, saved


def test_a_continued_flight_is_the_uninterrupted_one_bit_for_bit(archive, flown):
    folder, whole, saving, saved = flown
    continued = run_scenario(_spec(archive, folder / "continued", resume_from=saved))
    for run in (saving, continued):
        assert _same_bits(run.result.time, whole.result.time)
        assert _same_bits(run.result.values, whole.result.values)
        assert run.report.communication_points == whole.report.communication_points == 3001
        assert run.report.grid_steps == whole.report.grid_steps
    for name in ("saving", "continued"):
        assert (folder / name / "results.csv").read_bytes() == (folder / "whole" / "results.csv").read_bytes()
        assert _summary(folder / name) == _summary(folder / "whole")
    assert [r.time for r in continued.summary.releases] == [8.0, 20.0]  # one before, one after 12 s


def test_a_checkpoint_continued_in_a_fresh_process(archive, flown):
    folder, _, _, saved = flown
    command = [sys.executable, "-m", "vtol_cosim.cli", "run", str(archive), "--out", str(folder / "fresh")]
    command += ["--stop", str(STOP), "--seed", "7", "--from", str(saved)]
    command += [f"--set={o.component}.{o.parameter}={o.value}" for o in RELEASES]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (folder / "fresh" / "results.csv").read_bytes() == (folder / "whole" / "results.csv").read_bytes()
    assert _summary(folder / "fresh") == _summary(folder / "whole")


def test_the_same_checkpoint_gives_the_same_bytes(archive, flown, tmp_path):
    _, _, _, saved = flown
    again = tmp_path / "again.vck"
    run_scenario(_spec(archive, None, checkpoints=((AT, again),)))
    assert again.read_bytes() == saved.read_bytes()
    checkpoint = read_checkpoint(saved)
    assert checkpoint.time == AT
    assert sorted(checkpoint.states) == ["Controller", "PayloadRelease", "Plant", "Trajectory", "Wind"]
    assert checkpoint.rows.shape[0] == round(AT / 0.01) + 1 and checkpoint.rows[-1, 0] == AT


def test_a_branch_changes_a_release_after_the_checkpoint(archive, flown, tmp_path):
    _, _, _, saved = flown
    later = Override("PayloadRelease", "t_release_left", 25.005)  # off the grid: a point of its own
    branch = run_scenario(_spec(archive, tmp_path / "branch", later, resume_from=saved))
    alone = run_scenario(_spec(archive, tmp_path / "alone", later, processes=1))
    assert _same_bits(branch.result.values, alone.result.values)
    assert _same_bits(branch.result.time, alone.result.time)
    assert (tmp_path / "branch" / "results.csv").read_bytes() == (
        tmp_path / "alone" / "results.csv"
    ).read_bytes()
    assert [r.time for r in branch.summary.releases] == [8.0, 25.005]


def test_a_later_release_is_set_after_the_state_not_flown_again(archive, flown, tmp_path, monkeypatch):
    """t_release_left is tunable and an event time after 12 s before and after the change: the branch
    restores every saved state and sets the new time, flying nothing again, bit-identical to the
    flight from 0. The right release (8 s, before the checkpoint) moved after it is no such change:
    flown again, and refused, as a release at 8 s is in the recorded prefix."""
    _, _, _, saved = flown
    later = Override("PayloadRelease", "t_release_left", 23.0)
    alone = run_scenario(_spec(archive, None, later))
    flown_again = []
    original = checkpoint.CheckpointSession._fly_again
    monkeypatch.setattr(
        checkpoint.CheckpointSession,
        "_fly_again",
        lambda self, execution, slave, *rest: (
            flown_again.append(slave.name) or original(self, execution, slave, *rest)
        ),
    )
    branch = run_scenario(_spec(archive, None, later, resume_from=saved))
    assert flown_again == []
    assert _same_bits(branch.result.values, alone.result.values)
    assert [r.time for r in branch.summary.releases] == [8.0, 23.0]
    moved = Override("PayloadRelease", "t_release_right", 25.0)
    with pytest.raises(
        ConfigurationError, match=r"PayloadRelease's outputs differ .* at t = 8 s.*t_release_right"
    ):
        run_scenario(_spec(archive, None, moved, resume_from=saved))
    assert flown_again == ["PayloadRelease"]


@pytest.fixture
def instantiated(monkeypatch):
    """The names of the FMU instances made, in order."""
    made = []
    original = Slave.instantiate
    monkeypatch.setattr(Slave, "instantiate", lambda slave: made.append(slave.name) or original(slave))
    return made


@pytest.fixture
def session():
    """The session a test's runs share (the instances they keep), closed after it."""
    with Session() as shared:
        yield shared


def test_a_branch_continues_in_the_instances_the_run_before_kept(archive, tmp_path, instantiated, session):
    """keep_instances: the branch makes no instance, it sets the saved states into those the flight
    that wrote the checkpoint left, and flies bit-identically to the flight from 0; a run of another
    stop time, or kept instances whose outputs at the start are not the checkpoint's, make their own."""
    fly = partial(run_scenario, session=session)
    saved, later = tmp_path / "at12.vck", Override("PayloadRelease", "t_release_left", 23.0)
    fly(_spec(archive, None, checkpoints=((AT, saved),), keep_instances=True))
    assert len(instantiated) == 5
    alone = fly(_spec(archive, None, later))
    assert len(instantiated) == 10  # not a keeping run: its own instances, the kept ones untouched
    branch = fly(_spec(archive, None, later, resume_from=saved, keep_instances=True))
    assert len(instantiated) == 10
    assert _same_bits(branch.result.values, alone.result.values)
    assert branch.report.initialization_iterations == alone.report.initialization_iterations
    again = fly(_spec(archive, None, later, resume_from=saved, keep_instances=True))  # kept by branch
    assert len(instantiated) == 10 and _same_bits(again.result.values, alone.result.values)
    session.kept.kept.start_row[0] += 1.0  # as if they had been initialised otherwise
    fly(_spec(archive, None, later, resume_from=saved, keep_instances=True))
    assert len(instantiated) == 15
    shorter = ScenarioSpec(archive, stop_time=25.0, seed=7, overrides=(RELEASES[0], later), resume_from=saved)
    short = fly(replace(shorter, keep_instances=True))
    assert len(instantiated) == 20
    assert _same_bits(short.result.values, fly(replace(shorter, resume_from=None)).result.values)


def test_what_takes_effect_before_the_checkpoint_is_refused(archive, flown, tmp_path):
    _, _, _, saved = flown
    earlier = Override("PayloadRelease", "t_release_left", 10.0)
    with pytest.raises(
        ConfigurationError, match=r"PayloadRelease's outputs differ .* at t = 10 s.*t_release_left"
    ):
        run_scenario(_spec(archive, tmp_path / "a", earlier, resume_from=saved))
    assert not (tmp_path / "a").exists()  # the folder the refused run made is gone, lock file and all
    with pytest.raises(ConfigurationError, match=r"Wind's outputs .* differ .*\(seed\)"):
        run_scenario(ScenarioSpec(archive, stop_time=STOP, seed=8, overrides=RELEASES, resume_from=saved))
    with pytest.raises(ConfigurationError, match=r"taken with --step 0.01, this run has 0.005"):
        run_scenario(_spec(archive, tmp_path / "b", step_size=0.005, resume_from=saved))
    with pytest.raises(ConfigurationError, match=r"taken with --algorithm jacobi, this run has gauss-seidel"):
        run_scenario(_spec(archive, None, algorithm="gauss-seidel", resume_from=saved))
    with pytest.raises(ConfigurationError, match=r"^processes: checkpoints need the FMUs in one process"):
        run_scenario(_spec(archive, None, processes=2, resume_from=saved))
    with pytest.raises(ConfigurationError, match=r"12.005 s is not a communication point"):
        run_scenario(_spec(archive, None, checkpoints=((12.005, tmp_path / "x.vck"),)))
    with pytest.raises(ConfigurationError, match=r"x.vck: the folder of --checkpoint-out does not exist"):
        run_scenario(_spec(archive, None, checkpoints=((AT, tmp_path / "nowhere" / "x.vck"),)))
    assert not (tmp_path / "b").exists()  # what the checkpoint's header shows: refused before anything runs


def test_a_refused_continuation_leaves_the_earlier_run_in_its_folder(archive, flown, tmp_path):
    """Refused once its FMUs are up (its changed parameters act before the checkpoint), a run
    writes nothing into the folder and puts the earlier run's files back as they were: bad input
    loses nothing."""
    _, _, _, saved = flown
    folder = tmp_path / "kept"
    run_scenario(_spec(archive, folder, processes=1))
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    earlier = Override("PayloadRelease", "t_release_left", 10.0)
    with pytest.raises(ConfigurationError, match=r"PayloadRelease's outputs differ"):
        run_scenario(_spec(archive, folder, earlier, resume_from=saved))
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == before
    assert sorted(p.name for p in folder.iterdir() if not p.is_file()) == []  # nothing set aside is left
    assert len(before) == 9  # results.csv, .mat, summary.json, five plots, and the run's lock file


def test_gauss_seidel_branches_too(archive, tmp_path):
    saved = tmp_path / "gs.vck"
    run_scenario(_spec(archive, None, algorithm="gauss-seidel", checkpoints=((AT, saved),)))
    later = Override("PayloadRelease", "t_release_left", 24.0)
    branch = run_scenario(_spec(archive, None, later, algorithm="gauss-seidel", resume_from=saved))
    alone = run_scenario(_spec(archive, None, later, algorithm="gauss-seidel"))
    assert _same_bits(branch.result.values, alone.result.values)


def _corrupted(saved: Path, folder: Path) -> dict[str, tuple[Path, str]]:
    """Each kind of bad checkpoint file, and what its one-line refusal must say."""
    data = saved.read_bytes()
    head_end = data.index(b"\n", len(MAGIC)) + 1
    header = json.loads(data[len(MAGIC) : head_end - 1])
    cases: dict[str, tuple[bytes | None, str]] = {
        "truncated": (data[: len(data) // 2], "truncated checkpoint"),
        "header cut": (data[: len(MAGIC) + 10], "its header does not end"),
        "not one": (b"time,Plant.z\n0,0\n", "not a vtol-cosim checkpoint"),
        "empty": (b"", "not a vtol-cosim checkpoint"),
        "damaged": (data[:-100] + bytes(b ^ 0xFF for b in data[-100:]), "does not match its checksum"),
        "edited": (data.replace(b'"time": 12.0', b'"time": 11.0', 1), "does not match its checksum"),
        "other version": (
            data.replace(f'"vtol_cosim": "{__version__}"'.encode(), b'"vtol_cosim": "0.0.1"', 1),
            f"written by vtol-cosim 0.0.1, this is {__version__}",
        ),
        "other format": (data.replace(b'"format": 2', b'"format": 9', 1), "checkpoint format 9"),
        "bad header": (MAGIC + b"{not json\n" + data[head_end:], "its header is not readable"),
        "checksum": (data.replace(header["sha256"].encode(), b"0" * 64, 1), "does not match its checksum"),
    }
    paths = {}
    for name, (content, words) in cases.items():
        path = folder / f"{name.replace(' ', '_')}.vck"
        path.write_bytes(content)
        paths[name] = (path, words)
    os.mkfifo(folder / "fifo.vck")
    paths["fifo"] = (folder / "fifo.vck", "not a regular file")
    paths["folder"] = (folder, "not a regular file")
    paths["missing"] = (folder / "missing.vck", "cannot read the checkpoint")
    huge = folder / "huge.vck"
    with open(huge, "wb") as stream:  # sparse: no disk used
        stream.truncate(checkpoint_file.MAX_BYTES + 1)
    paths["too large"] = (huge, f"more than the {checkpoint_file.MAX_BYTES} a checkpoint may have")
    return paths


def test_bad_checkpoints_are_refused_with_one_line(flown, tmp_path):
    _, _, _, saved = flown
    for name, (path, words) in _corrupted(saved, tmp_path).items():
        with pytest.raises(ConfigurationError) as error:
            read_checkpoint(path)
        message = str(error.value)
        assert words in message, name
        assert message.startswith(f"{path}: ") and "\n" not in message, name


def test_bad_checkpoints_on_the_command_line_exit_2_without_a_traceback(archive, flown, tmp_path):
    _, _, _, saved = flown
    cases = _corrupted(saved, tmp_path)
    other = tmp_path / "other"
    other.mkdir()
    for name in ("truncated", "fifo", "other version"):
        path, words = cases[name]
        command = [sys.executable, "-m", "vtol_cosim.cli", "run", str(archive), "--out", str(other / name)]
        done = subprocess.run(command + ["--stop", "30", "--from", str(path)], capture_output=True, text=True)
        assert done.returncode == EXIT_BAD_INPUT, (name, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0] and "Traceback" not in done.stderr, name
        assert not (other / name).exists()


def test_a_checkpoint_of_another_system_is_refused(flown, tmp_path, toy_fmu_dir):  # noqa: F811
    _, _, _, saved = flown
    toy = write_system(
        tmp_path / "toy", [gain(k=-1.0), integrator(x0=1.0)], [Link("I.x", "G.u"), Link("G.y", "I.u")],
        stop=1.0, step=0.1, fmu_dir=toy_fmu_dir,
    )  # fmt: skip
    with pytest.raises(ConfigurationError, match="cannot serialise its FMU state"):
        run_scenario(ScenarioSpec(toy, checkpoints=((0.5, tmp_path / "toy.vck"),)))
    with pytest.raises(ConfigurationError, match="cannot serialise its FMU state"):
        run_scenario(ScenarioSpec(toy, resume_from=saved))


def test_a_checkpoint_from_another_scenario_is_refused(scenario_archive, flown):
    _, _, _, saved = flown
    with pytest.raises(ConfigurationError, match=r"another system: its SSD differs .*\(parameter Wind.W20: "):
        run_scenario(_spec(scenario_archive("calm"), None, resume_from=saved))


@pytest.mark.slow
def test_the_300_s_flight_continued_from_99_s_is_bit_identical(archive, tmp_path):
    saved = tmp_path / "at99.vck"
    whole = run_scenario(ScenarioSpec(archive, out_dir=tmp_path / "whole", processes=1))
    run_scenario(ScenarioSpec(archive, checkpoints=((99.0, saved),)))
    continued = run_scenario(ScenarioSpec(archive, out_dir=tmp_path / "continued", resume_from=saved))
    assert _same_bits(continued.result.values, whole.result.values)
    assert (tmp_path / "continued" / "results.csv").read_bytes() == (
        tmp_path / "whole" / "results.csv"
    ).read_bytes()
    assert _summary(tmp_path / "continued") == _summary(tmp_path / "whole")


def test_fmi3_fmus_checkpoint_and_continue_too(fmu3_path, flown, tmp_path, instantiated, session):
    from interop.test_fmpy import PROJECT_FMUS
    from vtol_cosim.build.fmus import pack_scenario

    fly = partial(run_scenario, session=session)
    fmu3_dir = [fmu3_path(name) for name in PROJECT_FMUS][0].parent
    archive = pack_scenario("simultaneous", fmu_dir=fmu3_dir, ssp_dir=tmp_path / "ssp")
    saved, seed = tmp_path / "fmi3.vck", Override("Wind", "seed", 7)  # --seed sets FMI 2.0 Integers only
    whole = fly(_spec(archive, None, seed, seed=None, checkpoints=((AT, saved),), keep_instances=True))
    later = Override("PayloadRelease", "t_release_left", 24.0)
    continued = fly(_spec(archive, None, seed, seed=None, resume_from=saved))
    made = len(instantiated)
    branch = fly(_spec(archive, None, seed, later, seed=None, resume_from=saved, keep_instances=True))
    alone = fly(_spec(archive, None, seed, later, seed=None))
    assert _same_bits(continued.result.values, whole.result.values)
    assert _same_bits(branch.result.values, alone.result.values)
    assert len(instantiated) == made + 5  # the branch made none (it took the kept ones), alone five
    with pytest.raises(ConfigurationError, match="another system"):  # the FMI 2.0 flight's checkpoint
        fly(_spec(archive, None, seed, seed=None, resume_from=flown[3]))
