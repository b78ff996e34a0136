"""Branching campaigns: flights that share a prefix continue each other's checkpoints, with the same rows.

The reference is the same campaign flown by LocalPool, every flight from 0: every column of
runs.parquet but the wall time must be equal.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
import pytest
from vtol_cosim.campaign.branching import BranchingPool, by_readiness, plan_branches
from vtol_cosim.campaign.run import prepare_campaign, run_campaign
from vtol_cosim.campaign.runner import LocalPool
from vtol_cosim.campaign.spec import Variation

STOP = 8.0
LEFT, RIGHT = ("4", "5.005", "6"), ("4", "6")


def _sweep(archive: Path, runs: int = 1, *extra: str):
    variations = [f"PayloadRelease.t_release_left={','.join(LEFT)}"]
    variations += [f"PayloadRelease.t_release_right={','.join(RIGHT)}", *extra]
    return prepare_campaign(
        archive, runs, variations=tuple(Variation.parse(v) for v in variations), stop_time=STOP
    )


@pytest.fixture(scope="module")
def archive(scenario_archive) -> Path:
    return scenario_archive("simultaneous")


def test_each_flight_continues_the_placed_one_it_shares_the_longest_prefix_with(archive):
    prepared = _sweep(archive, runs=2)
    flights = prepared.campaign.flights()
    branches = plan_branches(flights, prepared.archive)
    assert sorted(b.flight.run_id for b in branches) == sorted(f.run_id for f in flights)
    placed: dict[str, object] = {}
    for branch in branches:
        values = dict(branch.flight.values)
        if branch.parent is None:  # one root per seed: the flight whose releases come last
            assert (values["PayloadRelease.t_release_left"], values["PayloadRelease.t_release_right"]) == (
                "6",
                "6",
            )
        else:
            parent = placed[branch.parent]  # placed earlier
            assert parent.flight.seed == branch.flight.seed
            assert branch.resume_at in parent.saves
            mine, theirs = dict(branch.flight.values), dict(parent.flight.values)
            first = min(min(float(mine[n]), float(theirs[n])) for n in mine if mine[n] != theirs[n])
            # the last grid point of 10 ms strictly before the first release they differ in
            assert branch.resume_at < first <= branch.resume_at + 0.01 + 1e-9
        placed[branch.flight.run_id] = branch
    assert sum(b.parent is None for b in branches) == 2


def test_flights_are_handed_out_as_soon_as_they_can_start_parents_first(archive):
    """Placed latest releases first, flown soonest first: with equal paces a child can start when its
    parent reaches the checkpoint, so the flights from 0 come first, then by checkpoint time."""
    branches = plan_branches(_sweep(archive, runs=2).campaign.flights(), _sweep(archive).archive)
    ordered = by_readiness(branches)
    assert sorted(b.flight.run_id for b in ordered) == sorted(b.flight.run_id for b in branches)
    seen = set()
    for branch in ordered:
        assert branch.parent is None or branch.parent in seen
        seen.add(branch.flight.run_id)
    starts = [0.0 if b.resume_at is None else b.resume_at for b in ordered]
    assert starts == sorted(starts) and starts[:2] == [0.0, 0.0]
    assert ordered[2].resume_at == min(b.resume_at for b in branches if b.parent is not None)
    assert starts != [0.0 if b.resume_at is None else b.resume_at for b in branches]  # not the placing order


def test_flights_that_differ_in_more_than_event_times_share_nothing(archive):
    prepared = _sweep(archive, 1, "Wind.W20=7.72,15.4")
    branches = plan_branches(prepared.campaign.flights(), prepared.archive)
    roots = [b for b in branches if b.parent is None]
    assert len(roots) == 2 and {dict(b.flight.values)["Wind.W20"] for b in roots} == {"7.72", "15.4"}
    by_id = {b.flight.run_id: b for b in branches}
    for b in branches:
        if b.parent is not None:
            assert dict(by_id[b.parent].flight.values)["Wind.W20"] == dict(b.flight.values)["Wind.W20"]


def test_a_branching_campaign_gives_the_rows_of_flying_every_flight_from_0(archive, tmp_path):
    prepared = _sweep(archive)
    tables = []
    branching = BranchingPool(1)
    for name, backend in (("from0", LocalPool(1)), ("branched", branching)):
        result = run_campaign(prepared, tmp_path / name, backend, say=lambda _: None, plots=False)
        assert result.counts["ok"] == 6
        tables.append(result.table.drop(["wall_time"]).sort_by("run_id"))
    assert branching.resumed == 5  # every flight but the root continued a checkpoint
    assert tables[0].equals(tables[1])
    excursions = tables[1]["release1_excursion"].to_pylist()
    assert len(set(excursions)) > 1  # the flights differ: the rows compare something


def test_the_campaign_command_branches(archive, tmp_path, capsys):
    from vtol_cosim.cli import main

    vary = ["--vary", "PayloadRelease.t_release_left=4,6", "--vary", "PayloadRelease.t_release_right=6"]
    argv = ["campaign", str(archive), "--runs", "1", "--stop", "7", "--out", str(tmp_path / "c"), *vary]
    assert main([*argv, "--branch", "--workers", "1"]) == 0
    assert "shared prefixes flown once" in capsys.readouterr().out
    table = pq.read_table(tmp_path / "c" / "runs.parquet")
    assert table.num_rows == 2 and set(table["status"].to_pylist()) == {"ok"}
    assert main([*argv, "--branch", "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "--branch flies on local workers only" in capsys.readouterr().err
