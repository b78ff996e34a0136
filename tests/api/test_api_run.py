"""`vtol_cosim.run`: the flight of the reference (tests/data/performance_reference.npz) bit for bit,
the command's results.csv bit for bit, its arguments as the command's flags, errors naming them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import vtol_cosim
from performance.test_results import ALGORITHMS, STOP, _key, archive, reference  # noqa: F401 (fixtures)
from vtol_cosim.cli import main
from vtol_cosim.errors import ConfigurationError

RELEASES = {"PayloadRelease.t_release_right": 1.005, "PayloadRelease.t_release_left": 2.5}


def _csv(path: Path) -> tuple[list[str], np.ndarray]:
    header, *rows = path.read_text().splitlines()
    return header.split(","), np.array([[float(v) for v in row.split(",")] for row in rows])


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_run_flies_the_reference_bit_for_bit(archive, reference, algorithm):  # noqa: F811
    result = vtol_cosim.run(archive, stop=STOP, parameters=RELEASES, algorithm=algorithm)
    key = _key(algorithm)
    assert isinstance(result, vtol_cosim.Result)
    assert result.columns == tuple(reference["columns"].tolist())
    assert np.array_equal(result.time, reference[f"{key}_time"])
    assert np.array_equal(result.recording.values, reference[f"{key}_values"])
    frame = result.to_pandas()
    assert list(frame.columns) == list(result.columns) and frame.index.name == "time"
    assert np.array_equal(frame.index.to_numpy(), result.time)
    assert np.array_equal(frame.to_numpy(), reference[f"{key}_values"])
    assert np.array_equal(result["Plant.z"], frame["Plant.z"].to_numpy())
    assert result.report.communication_points == len(result.time) == 302  # 300 steps and 1.005 s
    assert result.files == ()


def test_run_equals_the_commands_results_csv_with_parameters_and_seed(archive, tmp_path):  # noqa: F811
    """The same flight as `vtol-cosim run --set ... --seed ...`: the results.csv of the command and
    of `run(out=...)` hold the doubles `run` returns, bit for bit; the summary is the flight's."""
    command = ["run", str(archive), "--stop", "2", "--seed", "7", "--out", str(tmp_path / "cli")]
    command += ["--set", "Controller.Kp_t=30", "--processes", "1"]
    assert main(command) == 0
    result = vtol_cosim.run(
        archive, stop=2, seed=7, parameters={"Controller.Kp_t": 30}, out=tmp_path / "api", plots=False
    )
    for folder in ("cli", "api"):
        header, rows = _csv(tmp_path / folder / "results.csv")
        assert header == ["time", *result.columns]
        assert np.array_equal(rows[:, 0], result.time)
        assert np.array_equal(rows[:, 1:], result.recording.values)
    assert sorted(p.name for p in result.files) == ["results.csv", "results.mat", "summary.json"]
    assert result.summary is not None and result.summary.stop_time == 2.0
    default = vtol_cosim.run(archive, stop=2, seed=7)
    assert not np.array_equal(default.recording.values, result.recording.values)  # Kp_t took effect


def test_a_system_that_is_no_flight_has_no_summary(ring):
    result = vtol_cosim.run(ring, stop=0.5)
    assert result.summary is None and result.time[-1] == 0.5 and "A.x" in result.columns


@pytest.mark.parametrize(
    ("arguments", "python", "flag"),
    [
        ({"step": -1.0}, "step: step must be positive, not -1 s", ["--step", "-1"]),
        ({"stop": float("nan")}, "stop: must be finite, not nan", ["--stop", "nan"]),
        ({"seed": 1.5}, "seed: must be an integer, not 1.5", None),
        ({"processes": 3}, "processes: must be 1, 2 or auto, not 3", None),
        ({"algorithm": "newton"}, "algorithm: unknown algorithm 'newton'", None),
        ({"parameters": {"Nope": 1.0}}, "parameters: 'Nope': expected 'Component.variable'", None),
        ({"parameters": ["Wind.W20"]}, "parameters: must be a mapping", None),
        ({"parameters": {"Wind.nothing": 1.0}}, "parameters['Wind.nothing']: ", ["--set", "Wind.nothing=1"]),
    ],
)
def test_errors_name_the_argument_and_the_command_its_flag(ring, arguments, python, flag, capsys):
    with pytest.raises(ConfigurationError) as raised:
        vtol_cosim.run(ring, **arguments)
    assert str(raised.value).startswith(python) and "--" not in str(raised.value)
    if flag is not None:
        assert main(["run", str(ring), "--out", str(ring.parent / "out"), *flag]) == 2
        err = capsys.readouterr().err
        expected = python.replace(next(iter(arguments)), flag[0], 1) if flag[0] != "--set" else "--set Wind"
        assert err.startswith(f"vtol-cosim: error: {expected}"), err


def test_the_command_names_its_flags_for_the_arguments_of_the_library(ring, capsys):
    out = str(ring.parent / "flags")
    assert main(["run", str(ring), "--out", out, "--seed", "3"]) == 2
    err = capsys.readouterr().err
    assert "vtol-cosim: error: --seed: no component has an Integer parameter 'seed'" in err
    assert main(["run", str(ring), "--out", out, "--extrapolate", "A.q=1"]) == 2
    assert capsys.readouterr().err.startswith("vtol-cosim: error: --extrapolate: 'A.q' is not a connected")


def test_open_source_gives_the_system_while_it_lasts(ring, tmp_path):
    with vtol_cosim.open_source(ring) as system:
        assert system.name == "ring" and [c.name for c in system.components] == ["A", "B", "C"]
    with pytest.raises(ConfigurationError, match=r"nowhere: unknown scenario, and no such file or folder"):
        with vtol_cosim.open_source(tmp_path / "nowhere"):
            pass
