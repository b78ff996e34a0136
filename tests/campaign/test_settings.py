"""`campaign --set/--step/--algorithm` and the coupling options (issue 26): every flight of the
campaign is the flight `run` flies with the same options, and a folder keeps one set of settings."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from vtol_cosim.campaign.spec import Campaign, FlightSettings, run_id
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_BAD_INPUT
from vtol_cosim.plan.checks import Override

OPTIONS = ["--step", "0.005", "--algorithm", "gauss-seidel", "--set", "Controller.Kp_t=30"]


def test_a_campaign_flies_what_run_flies_with_the_same_options(tmp_path, capsys):
    out = tmp_path / "camp"
    assert (
        main(
            ["campaign", "calm", "--runs", "1", "--stop", "3", "--workers", "1", *OPTIONS, "--out", str(out)]
        )
        == 0
    )
    (row,) = pd.read_parquet(out / "runs.parquet").to_dict("records")
    single = tmp_path / "single"
    run = ["run", "calm", "--stop", "3", "--seed", str(row["seed"]), *OPTIONS, "--outputs", "summary"]
    assert main([*run, "--out", str(single)]) == 0
    summary = json.loads((single / "summary.json").read_text())
    assert summary["step_size"] == 0.005 and summary["algorithm"] == "gauss-seidel"
    for name in ("tracking_rmse", "altitude_rmse", "peak_roll", "end_time"):
        assert row[name] == summary[name], name
    default = ["campaign", "calm", "--runs", "1", "--stop", "3", "--workers", "1", "--out", str(out)]
    capsys.readouterr()
    assert main(default) == EXIT_BAD_INPUT  # the folder's flights were flown with other settings
    assert "holds flights flown with other settings" in capsys.readouterr().err


def test_default_settings_keep_the_run_ids_and_others_change_them():
    plain = Campaign("calm", 2, 10.0).flights()
    assert [f.run_id for f in plain] == [run_id("calm", f.seed, {}, 10.0) for f in plain]
    stepped = Campaign("calm", 2, 10.0, settings=FlightSettings(step_size=0.005)).flights()
    assert not {f.run_id for f in plain} & {f.run_id for f in stepped}
    both = FlightSettings(overrides=(Override("Wind", "W20", "3"),))
    with pytest.raises(Exception, match="both set and varied"):
        from vtol_cosim.campaign.spec import Variation

        Campaign("calm", 1, 10.0, variations=(Variation.parse("Wind.W20=1,2"),), settings=both)


def test_branching_refuses_what_checkpoints_cannot_continue(tmp_path, capsys):
    argv = ["campaign", "calm", "--runs", "1", "--branch", "--algorithm", "adaptive", "--out", str(tmp_path)]
    assert main(argv) == EXIT_BAD_INPUT
    assert "--branch: --branch continues checkpoints" in capsys.readouterr().err
