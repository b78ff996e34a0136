"""The swap: a replacement checked against its contract, flown under its own names, recorded
under the contract's; what a user may get wrong, refused in one line."""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from swap_fmus.edited import edited_fmu
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.cli import main
from vtol_cosim.components.archive import write_swapped_archive
from vtol_cosim.components.options import replacements_of
from vtol_cosim.components.swap import ContractMismatch, Replacement, replace_components
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.plan.checks import connection_map, read_fmu_infos
from vtol_cosim.ssp.reader import open_system

DEG = '<Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>'


def _fly(archive: Path, **spec) -> dict:
    run = run_scenario(ScenarioSpec(archive, stop_time=3.0, processes=1, **spec))
    return {name: run.result[name] for name in run.result.columns}


def test_our_own_controller_swapped_in_flies_bit_identically(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    copy = tmp_path / "MyController.fmu"
    copy.write_bytes(fmu_path("Controller").read_bytes())
    ours, swapped = (
        _fly(scenario_archive("calm")),
        _fly(scenario_archive("calm"), replace={"Controller": copy}),
    )
    assert ours.keys() == swapped.keys()
    for name in ours:
        np.testing.assert_array_equal(ours[name], swapped[name], err_msg=name)


def test_renamed_variables_fly_through_replace_map(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    renamed = edited_fmu(
        fmu_path("Controller"), tmp_path / "Renamed.fmu", renames={"theta": "pitch", "omega1": "rotor1"}
    )
    with pytest.raises(ContractMismatch) as refused:
        _fly(scenario_archive("calm"), replace={"Controller": renamed})
    assert "Renamed.fmu has no input theta [rad], wired from Plant.theta" in str(refused.value)
    assert "has no output omega1 [rad/s], wired to Plant.omega1" in str(refused.value)
    mapped = replacements_of([f"Controller={renamed}"], ["theta=pitch", "Controller.omega1=rotor1"])
    swapped = _fly(scenario_archive("calm"), replace={"Controller": mapped[0]})
    ours = _fly(scenario_archive("calm"))
    assert swapped.keys() == ours.keys()  # recorded under the contract's names
    for name in ours:
        np.testing.assert_array_equal(swapped[name], ours[name], err_msg=name)
    python_form = {"Controller": (renamed, {"theta": "pitch", "omega1": "rotor1"})}  # the API's own form
    np.testing.assert_array_equal(
        _fly(scenario_archive("calm"), replace=python_form)["Plant.z"], ours["Plant.z"]
    )
    with pytest.raises(
        ContractMismatch,
        match="--replace-map thetaa=x: Controller has no connector or bound parameter thetaa",
    ):
        _fly(
            scenario_archive("calm"),
            replace={"Controller": (renamed, {"theta": "pitch", "omega1": "rotor1", "thetaa": "x"})},
        )


def test_units_convert_as_ssp_converts_them(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    in_degrees = edited_fmu(
        fmu_path("Controller"), tmp_path / "Deg.fmu", units={"theta": "deg"}, unit_definitions=DEG
    )
    with open_system(scenario_archive("calm")) as system:
        swapped = replace_components(system, {"Controller": in_degrees})
        infos, problems = read_fmu_infos(swapped)
        theta = next(c for c in swapped.connections if c.end == "Controller.theta")
        assert connection_map(swapped, theta, infos).factor == pytest.approx(180 / np.pi, rel=1e-15)


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        ({"units": {"theta": "deg"}}, "unit 'deg' has no definition, so 'rad' cannot convert to 'deg'"),
        ({"units": {"theta": "m"}}, "theta: unit 'rad' (rad) cannot convert to 'm' (m)"),
        ({"causality": {"theta": "local"}}, "theta is a local in Bad.fmu; the contract needs an input"),
    ],
)
def test_mismatches_are_named_and_nothing_flies(
    edit: dict,
    expected: str,
    scenario_archive: Callable[[str], Path],
    fmu_path: Callable[[str], Path],
    tmp_path: Path,
) -> None:
    if edit.get("causality"):
        edit["units"] = {}
    bad = edited_fmu(fmu_path("Controller"), tmp_path / "Bad.fmu", **edit)
    out = tmp_path / "out"
    with pytest.raises(ContractMismatch, match="does not fit the contract") as refused:
        run_scenario(
            ScenarioSpec(scenario_archive("calm"), out_dir=out, stop_time=1.0, replace={"Controller": bad})
        )
    assert expected in str(refused.value)
    assert not (out / "results.csv").exists()


def test_parameters_the_scenario_binds_must_be_there(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    renamed = edited_fmu(fmu_path("Controller"), tmp_path / "Ff.fmu", renames={"com_feedforward": "trim"})
    with open_system(scenario_archive("physical")) as system:
        with pytest.raises(
            ContractMismatch, match="Ff.fmu has no parameter com_feedforward, which Controller.ssv binds"
        ):
            replace_components(system, {"Controller": renamed})
        swapped = replace_components(
            system, [Replacement("Controller", renamed, (("com_feedforward", "trim"),))]
        )
        binding = swapped.component("Controller").parameter_bindings[0]
        assert ("trim", True) in [(v.name, v.value) for v in binding.values]


def test_cli_refuses_with_exit_2_in_one_line(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path, capsys
) -> None:
    code = main(
        [
            "run",
            str(scenario_archive("calm")),
            "--out",
            str(tmp_path / "o"),
            "--stop",
            "1",
            "--replace",
            f"Controller={fmu_path('Plant')}",
            "--replace",
            f"Autopilot={fmu_path('Plant')}",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1
    assert "no component Autopilot to replace" in err
    assert not (tmp_path / "o" / "results.csv").exists()
    assert main(["run", "calm", "--out", str(tmp_path / "o"), "--replace", "Controller"]) == 2
    assert "expected COMPONENT=FILE.fmu" in capsys.readouterr().err


def test_replace_map_file_and_errors(tmp_path: Path) -> None:
    mapping = tmp_path / "names.txt"
    mapping.write_text("# contract = mine\ntheta=pitch\nphi = roll  # roll angle\n", encoding="utf-8")
    (only,) = replacements_of(["Controller=c.fmu"], [str(mapping)])
    assert only.names == (("theta", "pitch"), ("phi", "roll")) and only.fmu.is_absolute()
    with pytest.raises(Exception, match="say which component"):
        replacements_of(["Controller=c.fmu", "Plant=p.fmu"], ["theta=pitch"])
    with pytest.raises(Exception, match="neither NAME=YOURS nor a readable mapping file"):
        replacements_of(["Controller=c.fmu"], [str(tmp_path / "missing.txt")])
    nested = tmp_path / "names.json"
    nested.write_text('{"Controller": {"theta": "pitch"}, "Plant": {"z": "h"}}', encoding="utf-8")
    controller, plant = replacements_of(["Controller=c.fmu", "Plant=p.fmu"], [str(nested)])
    assert controller.names == (("theta", "pitch"),) and plant.names == (("z", "h"),)
    flat = tmp_path / "flat.json"
    flat.write_text('{"theta": "pitch"}', encoding="utf-8")
    assert replacements_of(["Controller=c.fmu"], [str(flat)])[0].names == (("theta", "pitch"),)
    flat.write_text("[1, 2]", encoding="utf-8")
    with pytest.raises(Exception, match='expected {"NAME": "YOURS"}'):
        replacements_of(["Controller=c.fmu"], [str(flat)])


def test_swapped_archive_holds_the_replacement_under_its_names(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    renamed = edited_fmu(fmu_path("Controller"), tmp_path / "R.fmu", renames={"theta": "pitch"})
    (replacement,) = replacements_of([f"Controller={renamed}"], ["theta=pitch"])
    archive = write_swapped_archive(scenario_archive("calm"), (replacement,), tmp_path / "swapped.ssp")
    with zipfile.ZipFile(archive) as zf:
        assert zf.read("resources/Controller.fmu") == renamed.read_bytes()
        ssd = zf.read("SystemStructure.ssd").decode()
    assert 'endConnector="pitch"' in ssd and 'endConnector="theta"' not in ssd
    np.testing.assert_array_equal(_fly(archive)["Plant.z"], _fly(scenario_archive("calm"))["Plant.z"])


@pytest.mark.parametrize("role", ["Controller", "Plant", "Wind", "Trajectory", "PayloadRelease"])
def test_an_fmi3_component_flies_in_the_fmi2_system(
    role: str, scenario_archive: Callable[[str], Path], fmu3_path: Callable[[str], Path]
) -> None:
    swapped = _fly(scenario_archive("calm"), replace={role: fmu3_path(role)})
    ours = _fly(scenario_archive("calm"))
    assert swapped.keys() == ours.keys()
    for name in ("Plant.z", "Plant.theta", "Controller.omega1", "Wind.wind_x", "PayloadRelease.mass"):
        np.testing.assert_array_equal(swapped[name], ours[name], err_msg=name)


def test_campaign_replace_packs_the_swapped_system_once(
    fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    mine = tmp_path / "Mine.fmu"
    mine.write_bytes(fmu_path("Controller").read_bytes())
    common = [
        "campaign",
        "calm",
        "--runs",
        "1",
        "--stop",
        "1",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "c"),
    ]
    assert main([*common, "--replace", f"Controller={mine}"]) == 0
    [packed] = (tmp_path / "c").glob("swapped-*.ssp")
    assert main([*common, "--replace", f"Controller={mine}"]) == 0  # resumes: nothing to fly
    assert list((tmp_path / "c").glob("swapped-*.ssp")) == [packed]
    assert main([*common, "--replace", f"Controller={fmu_path('Plant')}"]) == 2  # refused before any flight


def test_a_refused_campaign_with_replace_leaves_no_swapped_archive_and_names_the_scenario(
    fmu_path: Callable[[str], Path], tmp_path: Path, capsys
) -> None:
    """A folder of a plain campaign, then one with --replace into it: refused (another scenario),
    the line names the scenario and its replacement, and the packed archive is gone again; a
    refused first command into a new folder leaves no folder either."""
    mine = tmp_path / "Mine.fmu"
    mine.write_bytes(fmu_path("Controller").read_bytes())
    out = tmp_path / "c"
    common = ["campaign", "calm", "--runs", "1", "--stop", "1", "--workers", "1", "--out", str(out)]
    assert main(common) == 0
    before = sorted(p.name for p in out.iterdir())
    capsys.readouterr()
    assert main([*common, "--replace", f"Controller={mine}"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not of 'calm with Controller=Mine.fmu (swapped-" in err, err
    assert sorted(p.name for p in out.iterdir()) == before
    fresh = tmp_path / "new" / "d"
    assert main([*common[:-1], str(fresh), "--replace", f"Controller={mine}", "--set", "Nobody.k=1"]) == 2
    assert not (tmp_path / "new").exists()


def test_validate_and_swap_commands(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path, capsys
) -> None:
    archive = str(scenario_archive("staggered"))
    assert main(["validate", archive, "--replace", f"Controller={fmu_path('Wind')}"]) == 2
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "--replace Controller: 'Controller.x': Wind.fmu has no input x [m], wired from Plant.x"
    assert len(lines) == 27 and lines[-1].endswith(
        ": 26 errors (--replace against the contract; --replace-map NAME=YOURS where your FMU calls a "
        "variable otherwise)"
    )
    mine = tmp_path / "Mine.fmu"
    mine.write_bytes(fmu_path("Controller").read_bytes())
    assert main(["validate", archive, "--replace", f"Controller={mine}"]) == 0
    assert main(["swap", archive, "--replace", f"Controller={mine}", "--out", str(tmp_path / "s.ssp")]) == 0
    assert "wrote" in capsys.readouterr().out and (tmp_path / "s.ssp").is_file()
    assert main(["swap", archive, "--out", str(tmp_path / "t.ssp")]) == 2
    assert (
        main(
            ["swap", archive, "--replace", f"Controller={fmu_path('Wind')}", "--out", str(tmp_path / "u.ssp")]
        )
        == 2
    )
    assert not (tmp_path / "t.ssp").exists() and not (tmp_path / "u.ssp").exists()
    assert main(["validate", str(tmp_path / "s.ssp")]) == 0  # the archive swap wrote is a valid system


def test_an_ssd_folder_reaching_outside_itself_is_packed_whole(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path
) -> None:
    folder = tmp_path / "mine"
    with zipfile.ZipFile(scenario_archive("calm")) as zf:
        zf.extractall(folder)
    (tmp_path / "fmus").mkdir()
    (folder / "resources" / "Plant.fmu").rename(tmp_path / "fmus" / "Plant.fmu")
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('source="resources/Plant.fmu"', 'source="../fmus/Plant.fmu"'))
    mine = tmp_path / "Mine.fmu"
    mine.write_bytes(fmu_path("Controller").read_bytes())
    packed = write_swapped_archive(folder, (Replacement("Controller", mine),), tmp_path / "p.ssp")
    np.testing.assert_array_equal(_fly(packed)["Plant.z"], _fly(scenario_archive("calm"))["Plant.z"])


def _refusals(tmp_path: Path, fmu_path: Callable[[str], Path]) -> dict[str, tuple[list[str], str]]:
    """What a user may get wrong: the --replace arguments, and what the one-line error says."""
    ours = fmu_path("Controller")
    (tmp_path / "text.fmu").write_text("not a zip", encoding="utf-8")
    exchange = edited_fmu(ours, tmp_path / "Exchange.fmu", model_exchange=True)
    integer = edited_fmu(ours, tmp_path / "Int.fmu", types={"theta": "Integer"})
    output = edited_fmu(ours, tmp_path / "Out.fmu", causality={"theta": "output"})
    wind = edited_fmu(fmu_path("Wind"), tmp_path / "Wind.fmu", units={"W20": "rad"})
    mine = f"Controller={ours}"
    return {
        "missing": ([f"Controller={tmp_path / 'none.fmu'}"], "none.fmu: FMU not found"),
        "folder": ([f"Controller={tmp_path}"], "is a folder, not an FMU file"),
        "not a zip": ([f"Controller={tmp_path / 'text.fmu'}"], "text.fmu: not a valid FMU (a zip archive"),
        "model exchange": (
            [f"Controller={exchange}"],
            "the FMU's binary has no fmi2CompletedIntegratorStep, a function of its ModelExchange interface",
        ),
        "Integer for Real": (
            [f"Controller={integer}"],
            "theta is Integer in Int.fmu; the contract needs Real",
        ),
        "causality": ([f"Controller={output}"], "theta is an output in Out.fmu; the contract needs an input"),
        "twice": ([mine, "--replace", mine], "--replace Controller: Controller is replaced twice"),
        "bound value's unit": (
            [f"Wind={wind}"],
            "W20: unit 'm/s' (m.s-1) cannot convert to 'rad' (rad) (Wind.ssv's unit to Wind.fmu's)",
        ),
        "no such component": ([f"Autopilot={ours}"], "no component Autopilot to replace (components: "),
        "map: no such contract name": (
            [mine, "--replace-map", "thetaa=theta"],
            "--replace-map thetaa=theta: Controller has no connector or bound parameter thetaa",
        ),
        "map: no such variable of yours": (
            [mine, "--replace-map", "theta=pitch"],
            "Controller.fmu has no input pitch (for theta) [rad], wired from Plant.theta",
        ),
        "map without replace": (["--replace-map", "theta=pitch"], "say which component"),
        "map: to a misfit": (  # phi_setpoint is recorded only, but mapped it must fit
            [mine, "--replace-map", "phi_setpoint=theta"],
            "theta is an input in Controller.fmu; the contract needs an output",
        ),
        "map: a name twice": (
            [mine, "--replace-map", "theta=pitch", "--replace-map", "theta=tilt"],
            "--replace-map Controller: theta is mapped twice (pitch and tilt)",
        ),
        "map: one of yours for two": (
            [mine, "--replace-map", "theta=pitch", "--replace-map", "phi=pitch"],
            "--replace-map Controller: pitch stands for two of the contract's names (theta and phi)",
        ),
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing",
        "folder",
        "not a zip",
        "model exchange",
        "Integer for Real",
        "causality",
        "twice",
        "bound value's unit",
        "no such component",
        "map: no such contract name",
        "map: no such variable of yours",
        "map without replace",
        "map: to a misfit",
        "map: a name twice",
        "map: one of yours for two",
    ],
)
def test_what_a_user_may_get_wrong_is_refused_in_one_line_before_anything_flies(
    case: str,
    scenario_archive: Callable[[str], Path],
    fmu_path: Callable[[str], Path],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    arguments, expected = _refusals(tmp_path, fmu_path)[case]
    if arguments[0] != "--replace-map":
        arguments = ["--replace", *arguments]
    out = tmp_path / "out"
    assert main(["run", str(scenario_archive("calm")), "--out", str(out), "--stop", "1", *arguments]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not out.exists()


def test_the_python_api_refuses_what_it_cannot_read(scenario_archive: Callable[[str], Path]) -> None:
    for replace in ({"Controller": 42}, [("Controller", "c.fmu")], {"Controller": ("c.fmu", "theta")}):
        with pytest.raises(ConfigurationError, match="expected"):
            run_scenario(ScenarioSpec(scenario_archive("calm"), stop_time=1.0, replace=replace))  # type: ignore[arg-type]


def test_swap_refuses_an_out_it_may_not_write_before_writing(
    scenario_archive: Callable[[str], Path], fmu_path: Callable[[str], Path], tmp_path: Path, capsys
) -> None:
    """--out a FIFO, a link to a device, the --replace FMU itself, the system, a 300-character
    name, a missing folder: each refused in one line naming --out, exit 2, the thing untouched."""
    import os

    archive = scenario_archive("staggered")
    mine = tmp_path / "Mine.fmu"
    mine.write_bytes(fmu_path("Controller").read_bytes())
    fmu_bytes = mine.read_bytes()
    fifo = tmp_path / "pipe.ssp"
    os.mkfifo(fifo)
    (tmp_path / "null.ssp").symlink_to("/dev/null")
    cases = {
        str(fifo): "device, FIFO or socket",
        str(tmp_path / "null.ssp"): "device, FIFO or socket",
        str(mine): "which this command reads",
        str(archive): "which this command reads",
        str(tmp_path / ("c" * 300 + ".ssp")): "too long",
        str(tmp_path / "missing" / "s.ssp"): "does not exist",
    }
    for out, words in cases.items():
        capsys.readouterr()
        assert main(["swap", str(archive), "--replace", f"Controller={mine}", "--out", out]) == 2, out
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and words in err and "--out" in err, err
    assert fifo.is_fifo() and (tmp_path / "null.ssp").is_symlink() and mine.read_bytes() == fmu_bytes
    assert not (tmp_path / "missing").exists()
