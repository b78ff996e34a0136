"""Campaign definitions without flying: seeds, run ids, combinations, the parquet schema, bad input."""

from __future__ import annotations

import argparse

import numpy as np
import pyarrow as pa
import pytest
from vtol_cosim.campaign.cli import register
from vtol_cosim.campaign.rows import row_schema
from vtol_cosim.campaign.spec import Campaign, Variation, flight_seed, run_id
from vtol_cosim.errors import ConfigurationError


def test_flight_seeds_are_the_spawned_streams_of_the_campaign_seed():
    """Seed i is the top 31 bits of SeedSequence(S).spawn(N)[i]'s first word, for any N."""
    for campaign_seed in (0, 1, 12345, 2**70):
        children = np.random.SeedSequence(campaign_seed).spawn(7)
        expected = [int(c.generate_state(1, np.uint32)[0]) >> 1 for c in children]
        assert [flight_seed(campaign_seed, i) for i in range(7)] == expected
        assert all(0 <= s < 2**31 for s in expected)  # an FMI Integer (Wind.seed's maximum 2**31 - 1)
    assert len({flight_seed(0, i) for i in range(1000)}) == 1000  # 31-bit words: collisions ~2e-4


def test_flights_are_seeds_times_the_cartesian_product_in_a_fixed_order():
    campaign = Campaign(
        "simultaneous",
        runs=3,
        stop_time=210.0,
        seed=4,
        variations=(Variation.parse("Wind.W20=7.72,15.4"), Variation.parse("Controller.Kp_t=20,25,30")),
    )
    flights = campaign.flights()
    assert len(flights) == 3 * 2 * 3 == campaign.runs * campaign.combinations
    assert [f.values for f in flights[:4]] == [
        (("Wind.W20", "7.72"), ("Controller.Kp_t", "20")),
    ] * 3 + [(("Wind.W20", "7.72"), ("Controller.Kp_t", "25"))]
    # every combination flies the same seeds (common random numbers), in seed order
    assert [f.seed for f in flights] == [flight_seed(4, i) for i in range(3)] * 6
    assert len({f.run_id for f in flights}) == len(flights)
    # more runs keep the first ones: a campaign grows without changing what was flown
    longer = Campaign("simultaneous", 5, 210.0, 4, campaign.variations).flights()
    assert {f.run_id for f in flights} < {f.run_id for f in longer}


def test_run_ids_are_stable_and_canonical():
    """The id is a pure function of (scenario, seed, values, stop): fixed here so that it cannot drift."""
    assert run_id("simultaneous", 1878776328, {"Wind.W20": "15.4"}, 300.0) == "0c3482558440dfe7"
    assert run_id("simultaneous", 1878776328, {"Wind.W20": "15.40"}, 300) == "0c3482558440dfe7"
    both = {"Wind.W20": "15.4", "Controller.Kp_t": "25"}
    assert run_id("s", 1, both, 300.0) == run_id("s", 1, dict(reversed(list(both.items()))), 300.0)
    others = [
        run_id("staggered", 1878776328, {"Wind.W20": "15.4"}, 300.0),
        run_id("simultaneous", 1878776329, {"Wind.W20": "15.4"}, 300.0),
        run_id("simultaneous", 1878776328, {"Wind.W20": "15.5"}, 300.0),
        run_id("simultaneous", 1878776328, {"Wind.W20": "15.4"}, 210.0),
    ]
    assert "0c3482558440dfe7" not in others and len(set(others)) == 4


def test_schema_has_a_column_per_varied_parameter_and_per_release_figure():
    campaign = Campaign(
        "staggered",
        1,
        300.0,
        variations=(Variation.parse("Wind.W20=7.72,23.2"), Variation.parse("Wind.mean_wind=true,false")),
    )
    schema = row_schema(campaign, release_slots=2, units={"Wind.W20": "m/s"})
    assert schema.field("Wind.W20").type == pa.float64()
    assert schema.field("Wind.W20").metadata[b"unit"] == b"m/s"
    assert schema.field("Wind.mean_wind").type == pa.string()
    for slot in (1, 2):
        assert schema.field(f"release{slot}_excursion").metadata[b"unit"] == b"m"
        assert schema.field(f"release{slot}_recovered").type == pa.bool_()
    assert "release3_time" not in schema.names
    assert schema.names[:4] == ["run_id", "scenario", "seed_index", "seed"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("Wind.W20", "expected Component.parameter=v1,v2,..."),
        ("W20=1,2", "expected Component.parameter=v1,v2,..."),
        ("Wind.W20=1,,2", "expected Component.parameter=v1,v2,..."),
        ("Wind.W20=7.72,7.720", "--vary Wind.W20: value 7.720 given twice"),
        ("Wind.seed=1,2", "--vary Wind.seed: seeds come from --seed and --runs"),
    ],
)
def test_malformed_variations_are_one_line_errors(text, message):
    with pytest.raises(ConfigurationError) as error:
        Variation.parse(text)
    assert message in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"runs": 0}, "--runs 0: must be at least 1"),
        ({"seed": -1}, "--seed -1: must be a non-negative integer"),
        ({"stop_time": 0.0}, "--stop 0: must be a positive number of seconds"),
        ({"variations": (Variation.parse("Wind.W20=1"), Variation.parse("Wind.W20=2"))}, "varied twice"),
    ],
)
def test_bad_campaigns_are_one_line_errors(kwargs, message):
    arguments = {"scenario": "simultaneous", "runs": 1, "stop_time": 210.0, **kwargs}
    with pytest.raises(ConfigurationError, match=message):
        Campaign(**arguments)


def test_command_line_options():
    parser = argparse.ArgumentParser(prog="vtol-cosim")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        ["campaign", "simultaneous", "--runs", "4", "--vary", "Wind.W20=7.72,15.4", "--out", "d"]
    )
    assert (args.runs, args.seed, args.vary, args.workers, args.scheduler, args.stop) == (
        4,
        0,
        ["Wind.W20=7.72,15.4"],
        None,
        None,
        None,
    )
    with pytest.raises(SystemExit) as exit_:  # argparse: not both places to run
        parser.parse_args(
            ["campaign", "s", "--runs", "1", "--out", "d", "--workers", "2", "--scheduler", "tcp://h:1"]
        )
    assert exit_.value.code == 2
    help_text = parser.format_help() + parser._subparsers._group_actions[0].choices["campaign"].format_help()
    for word in ("--vary Component.parameter=v1,v2,...", "--scheduler tcp://HOST:PORT", "SeedSequence"):
        assert word in help_text
