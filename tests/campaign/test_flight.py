"""A campaign flight records only what its summary reads and resets the FMU instances the flight
before it left (master/kept.py), and its row is still the row of a fresh run that records every
output (what every campaign flew before, and what `vtol-cosim run` records).

The reference is computed here, not stored: the single run of each flight's seed and values with
every output recorded, its summary made into a row by the same `flight_row`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pyarrow as pa
import pytest
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.campaign.flight import NOTHING_WRITTEN
from vtol_cosim.campaign.outcome import OK, Outcome
from vtol_cosim.campaign.rows import flight_row
from vtol_cosim.campaign.run import prepare_campaign, run_campaign
from vtol_cosim.campaign.runner import LocalPool
from vtol_cosim.campaign.spec import Variation
from vtol_cosim.errors import FmuError
from vtol_cosim.master.routing import SignalBuffers
from vtol_cosim.master.slave import Slave
from vtol_cosim.outputs.recorders import MemorySink, Recorder
from vtol_cosim.plan.checks import Override
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.session import Session
from vtol_cosim.ssp.reader import open_system
from vtol_cosim.study.summary import SUMMARY_COLUMNS, FlightSummary

STOP = 8.0


@pytest.fixture(scope="module")
def archive(scenario_archive) -> Path:
    return scenario_archive("staggered")


def test_only_the_plant_gives_more_than_its_connected_outputs_for_the_summary(archive):
    with open_system(archive) as system:
        plan = make_plan(system)
    buffers = SignalBuffers(plan)
    recorder = Recorder(plan, buffers, [MemorySink()], SUMMARY_COLUMNS)
    assert recorder.columns == tuple(c for c in plan.columns if c in SUMMARY_COLUMNS)
    assert set(recorder.columns) == set(SUMMARY_COLUMNS)
    # Plant.on_ground (the envelope's ground contact) is the one summary column no connection reads:
    # only its component gives more than its connected outputs, and of its types only the Booleans
    plant = plan.index("Plant")
    none: tuple[str, ...] = ()
    assert recorder.reads_all == tuple(
        ("Boolean",) if k == plant else none for k in range(len(plan.components))
    )
    slave_outputs = buffers.output_layout(plant, recorder.reads_all[plant])
    assert "on_ground" in slave_outputs["Boolean"][0]
    assert slave_outputs["Real"][0] == buffers.output_layout(plant, False)["Real"][0]  # connected ones
    connected = tuple(c for c in SUMMARY_COLUMNS if c != "Plant.on_ground")
    assert Recorder(plan, buffers, [MemorySink()], connected).reads_all == (none,) * len(plan.components)
    everything = Recorder(plan, buffers, [MemorySink()])
    assert everything.columns == plan.columns
    # every Trajectory output feeds the Controller: reading them all is reading the connected ones
    assert everything.reads_all[plant] and not everything.reads_all[plan.index("Trajectory")]
    assert Recorder(plan, buffers, []).reads_all == (none,) * len(plan.components)


def test_campaign_rows_are_those_of_single_runs_recording_every_output(archive, tmp_path):
    """Two seeds x both stores' release times (releases inside the 8 s flight), one worker process
    (so every flight after the first resets the instances of the one before): every column of
    runs.parquet but the wall time, bit for bit."""
    variations = (
        Variation.parse("PayloadRelease.t_release_left=4,6.005"),
        Variation.parse("PayloadRelease.t_release_right=5"),
    )
    prepared = prepare_campaign(archive, 2, variations=variations, stop_time=STOP)
    result = run_campaign(prepared, tmp_path / "c", LocalPool(1), say=lambda _: None, plots=False)
    assert result.counts[OK] == 4
    schema = result.table.schema
    expected = []
    for flight in prepared.campaign.flights():
        spec = ScenarioSpec(
            prepared.archive,
            stop_time=flight.stop_time,
            overrides=flight.overrides(),
            seed=flight.seed,
            outputs=NOTHING_WRITTEN,
        )
        full = run_scenario(spec)
        assert full.result is not None and len(full.result.columns) > len(SUMMARY_COLUMNS)
        outcome = Outcome(flight.run_id, OK, full.summary, None, 0.0)
        expected.append(flight_row(flight, outcome, schema, prepared.release_slots))
    reference = pa.Table.from_pylist(expected, schema=schema).drop(["wall_time"]).sort_by("run_id")
    rows = result.table.drop(["wall_time"]).sort_by("run_id")
    assert rows.equals(reference)
    assert rows.column("release2_time").null_count == 0  # both releases were in every flight


def _figures(summary: FlightSummary | None) -> dict:
    assert summary is not None
    return {k: v for k, v in vars(summary).items() if k not in ("wall_time", "real_time_factor")}


@pytest.fixture(scope="module")
def fmi3_archive(fmu3_path, tmp_path_factory) -> Path:
    """The staggered scenario with the FMI 3.0 FMUs (pythonfmu3: fmi3Reset)."""
    from interop.test_fmpy import PROJECT_FMUS
    from vtol_cosim.build.fmus import pack_scenario

    fmu3_dir = [fmu3_path(name) for name in PROJECT_FMUS][0].parent
    return pack_scenario("staggered", fmu_dir=fmu3_dir, ssp_dir=tmp_path_factory.mktemp("fmi3"))


@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_a_run_resets_the_instances_the_run_before_kept(version, archive, fmi3_archive, monkeypatch):
    """The second and third runs reset the first one's instances (none made anew), with another seed
    and another release time: each gives the summary of a fresh run, not the run before's."""
    archive = archive if version == "fmi2" else fmi3_archive
    calls = {"instantiate": 0, "reset": 0}
    for name in calls:
        original = getattr(Slave, name)

        def counted(self, *args, name=name, original=original):
            calls[name] += 1
            return original(self, *args)

        monkeypatch.setattr(Slave, name, counted)
    base = ScenarioSpec(archive, stop_time=STOP, record=SUMMARY_COLUMNS, keep_instances=True)
    runs = [
        replace(base, seed=seed, overrides=(Override("PayloadRelease", "t_release_left", left),))
        for seed, left in ((1, "4"), (2, "6"), (1, "4"))
    ]
    with Session() as session:  # a campaign flight process's, for the flights it flies
        kept_summaries = [run_scenario(spec, session=session).summary for spec in runs]
    assert calls == {"instantiate": 5, "reset": 10}  # five FMUs made once, reset twice
    fresh = [run_scenario(replace(spec, keep_instances=False, record=None)).summary for spec in runs[:2]]
    assert [_figures(s) for s in kept_summaries] == [_figures(s) for s in fresh + fresh[:1]]
    assert _figures(fresh[0]) != _figures(fresh[1])


def test_an_fmu_that_refuses_the_reset_gets_new_instances(archive, monkeypatch):
    """A kept instance whose reset fails: the run makes every instance anew and flies as a fresh one."""
    base = ScenarioSpec(archive, stop_time=STOP, record=SUMMARY_COLUMNS, keep_instances=True)
    second = replace(base, seed=2, overrides=(Override("PayloadRelease", "t_release_left", "6"),))
    made = []
    original = Slave.instantiate

    def counted(self):
        made.append(self.name)
        return original(self)

    def refuse(self, plan):
        raise FmuError(self.name, "fmi2Reset", None, "returned error")

    monkeypatch.setattr(Slave, "instantiate", counted)
    with Session() as session:
        run_scenario(replace(base, seed=1), session=session)
        monkeypatch.setattr(Slave, "reset", refuse)
        kept_run = run_scenario(second, session=session).summary
    assert len(made) == 10  # five, then five new ones
    assert _figures(kept_run) == _figures(run_scenario(replace(second, keep_instances=False)).summary)


def test_the_summary_reads_no_column_but_the_summary_columns(archive):
    """Every name `summarize` asks a result for (item, get, `in`) on a full recording with releases is
    one of SUMMARY_COLUMNS: a campaign flight, which records only those, loses nothing the summary
    reads (a column the summary begins to read must be added there, or this fails)."""
    from vtol_cosim.outputs.recorders import Result
    from vtol_cosim.study.summary import summarize

    asked: set[str] = set()

    class Asked(Result):
        def __getitem__(self, name):
            asked.add(name)
            return super().__getitem__(name)

        def __contains__(self, name):
            asked.add(name)
            return super().__contains__(name)

    overrides = (
        Override("PayloadRelease", "t_release_left", "4"),
        Override("PayloadRelease", "t_release_right", "6"),
    )
    run = run_scenario(
        ScenarioSpec(archive, stop_time=STOP, seed=1, overrides=overrides, outputs=NOTHING_WRITTEN)
    )
    assert run.result is not None and run.summary is not None and len(run.summary.releases) == 2
    full = run.result
    tracked = Asked(full.time, full.columns, full.values)
    summary = summarize(tracked, make_events(archive, overrides), scenario="s",
                        algorithm="jacobi", step_size=0.01, stop_time=STOP, wall_time=1.0)  # fmt: skip
    assert summary.releases == run.summary.releases
    assert asked - {"time"} == set(SUMMARY_COLUMNS)


def make_events(archive: Path, overrides: tuple[Override, ...]):
    """The event times of the system with `overrides` (the releases summarize looks at)."""
    with open_system(archive) as system:
        return make_plan(system, overrides).events


def test_a_run_with_checkpoints_records_every_output(archive, tmp_path):
    """A checkpoint holds every output: `record` with checkpoints is refused before anything runs."""
    from vtol_cosim.errors import ConfigurationError

    spec = ScenarioSpec(archive, stop_time=STOP, record=SUMMARY_COLUMNS, checkpoints=((1.0, tmp_path / "c"),))
    with pytest.raises(ConfigurationError, match="record them all with checkpoints") as refused:
        run_scenario(spec)
    assert refused.value.element == "record" and not (tmp_path / "c").exists()
