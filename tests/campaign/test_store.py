"""runs.parquet and its part files: what a kill leaves is read back, newest row wins, nothing flown twice."""

from __future__ import annotations

import pyarrow.parquet as pq
import pytest
from vtol_cosim.campaign.outcome import Outcome
from vtol_cosim.campaign.rows import flight_row, row_schema
from vtol_cosim.campaign.spec import Campaign, Variation
from vtol_cosim.campaign.store import RunStore
from vtol_cosim.errors import ConfigurationError

CAMPAIGN = Campaign("s", 3, 10.0, variations=(Variation.parse("Wind.W20=7.72,23.2"),))
SCHEMA = row_schema(CAMPAIGN, 2, {"Wind.W20": "m/s"})
FLIGHTS = CAMPAIGN.flights()
KEYS = ["Wind.W20", "seed_index", "run_id"]


def row(flight, status="ok", wall=1.0):
    return flight_row(flight, Outcome(flight.run_id, status, None, None, wall), SCHEMA, 2)


def test_parts_left_by_a_kill_are_read_back_and_win_over_older_rows(tmp_path):
    store = RunStore(tmp_path, SCHEMA)
    for flight in FLIGHTS[:4]:
        store.add(row(flight, "crashed" if flight is FLIGHTS[3] else "ok"))
    store.compact(KEYS)
    assert not (tmp_path / "runs.parts").exists()
    assert RunStore(tmp_path, SCHEMA).done() == {f.run_id for f in FLIGHTS[:3]}  # crashed flies again
    store.add(row(FLIGHTS[3], "ok", wall=2.0))  # ... and is flown again; then the command is killed
    store.add(row(FLIGHTS[4]))
    (tmp_path / "runs.parts" / "half-written.parquet").write_bytes(b"PAR1 cut short")
    reopened = RunStore(tmp_path, SCHEMA)
    table = reopened.table().to_pandas().set_index("run_id")
    assert len(table) == 5 and table.loc[FLIGHTS[3].run_id, "status"] == "ok"
    assert table.loc[FLIGHTS[3].run_id, "wall_time"] == 2.0
    assert reopened.done() == {f.run_id for f in FLIGHTS[:5]}
    reopened.compact(KEYS)
    on_disk = pq.read_table(tmp_path / "runs.parquet").to_pandas()
    assert list(on_disk["run_id"]) == [f.run_id for f in FLIGHTS[:5]]  # sorted by W20, seed index
    assert not (tmp_path / "runs.parts").exists()


def test_a_folder_of_another_campaign_is_refused(tmp_path):
    RunStore(tmp_path, SCHEMA).compact(KEYS)
    other = row_schema(Campaign("s", 1, 10.0, variations=(Variation.parse("Wind.W20=calm"),)), 2, {})
    with pytest.raises(
        ConfigurationError, match=r"runs.parquet: holds another campaign \(columns differ: Wind.W20\)"
    ):
        RunStore(tmp_path, other)
