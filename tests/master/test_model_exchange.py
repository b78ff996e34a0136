"""Model-exchange FMUs (issue 25): integrated by the master's CVode inside each communication step.

The FMUs are our own (tests/corpus/cme.c, built with gcc as FMI 2.0 and 3.0 ME-only FMUs):
Dahlquist x' = k x + u, BouncingBall (a state event per bounce), VanDerPol, Stair (time events).
Each alone is checked against fmpy's own model-exchange simulation (simulate_fmu with
fmi_type="ModelExchange") at the communication points, and against closed forms where there are
some; a system mixes ME and CS FMUs with inputs held over the steps (exact recursions).
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import fmpy
import numpy as np
import pandas as pd
import pytest
from corpus.cases import NS
from corpus.cme import build_me_fmu
from corpus.cversions import build_ctoy
from corpus.toys import HAVE_GCC
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.cli import main
from vtol_cosim.errors import ConfigurationError

pytestmark = pytest.mark.skipif(not HAVE_GCC, reason="the ME FMUs are compiled with gcc")

G, E = 9.81, 0.7  # BouncingBall's gravity and restitution


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("me") / "fmus"
    folder.mkdir()
    for model in ("Dahlquist", "BouncingBall", "VanDerPol", "Stair"):
        for version in (2, 3):
            build_me_fmu(folder, model, version)
    build_ctoy(folder, 2)
    return folder


def component(name: str, fmu: str, implementation: str | None = None, connectors: str = "") -> str:
    attribute = f' implementation="{implementation}"' if implementation else ""
    inner = f"<ssd:Connectors>{connectors}</ssd:Connectors>" if connectors else ""
    return f'<ssd:Component name="{name}" source="../fmus/{fmu}.fmu"{attribute}>{inner}</ssd:Component>'


def connector(name: str, kind: str) -> str:
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:Real/></ssd:Connector>'


def system(
    root: Path, fmus: Path, components: list[str], connections: list[tuple[str, str]], stop: float
) -> Path:
    """`root/sys/SystemStructure.ssd` with the FMUs in `root/fmus`; connections ("A.x", "B.u")."""
    if not (root / "fmus").exists():
        shutil.copytree(fmus, root / "fmus")
    wires = "".join(
        f'<ssd:Connection startElement="{a.split(".")[0]}" startConnector="{a.split(".")[1]}" '
        f'endElement="{b.split(".")[0]}" endConnector="{b.split(".")[1]}"/>'
        for a, b in connections
    )
    folder = root / "sys"
    folder.mkdir(exist_ok=True)
    (folder / "SystemStructure.ssd").write_text(
        f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {NS} version="1.0" name="me">'
        f'<ssd:System name="me"><ssd:Elements>{"".join(components)}</ssd:Elements>'
        f"{f'<ssd:Connections>{wires}</ssd:Connections>' if wires else ''}</ssd:System>"
        f'<ssd:DefaultExperiment startTime="0" stopTime="{stop}"/></ssd:SystemStructureDescription>'
    )
    return folder


def ours(folder: Path, h: float, **options) -> pd.DataFrame:
    spec = ScenarioSpec(folder, step_size=h, outputs=Outputs(False, False, False, False), **options)
    return run_scenario(spec).result.to_pandas().reset_index()


def fmpy_at(fmu: Path, times: np.ndarray, h: float, stop: float) -> pd.DataFrame:
    """fmpy's ME simulation (CVode, relative tolerance 1e-10) at `times`: where it records an event
    twice, the row after it (the right limit, which the master reads at a communication point)."""
    result = fmpy.simulate_fmu(
        str(fmu), fmi_type="ModelExchange", stop_time=stop, output_interval=h, relative_tolerance=1e-10
    )
    frame = pd.DataFrame({name: result[name] for name in result.dtype.names})
    rows = [frame[np.isclose(frame["time"], t, rtol=0, atol=1e-9)].iloc[-1] for t in times]
    return pd.DataFrame(rows).reset_index(drop=True)


CASES = [  # model, step, stop, outputs, tolerance of the comparison
    ("Dahlquist", 0.1, 5.0, ("x",), 1e-6),
    ("VanDerPol", 0.1, 10.0, ("x0", "x1"), 1e-5),
    ("BouncingBall", 0.05, 2.0, ("h", "v"), 1e-5),
    ("Stair", 0.3, 5.0, ("counter",), 0.0),
]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model, h, stop, names, atol", CASES, ids=[c[0] for c in CASES])
def test_an_me_only_fmu_equals_fmpys_model_exchange_simulation(
    tmp_path, fmus, model, h, stop, names, atol, version
):
    folder = system(tmp_path, fmus, [component("M", f"{model}{version}")], [], stop)
    mine = ours(folder, h, solver_tolerance=1e-10)
    assert len(mine) == round(stop / h) + 1
    theirs = fmpy_at(fmus / f"{model}{version}.fmu", mine["time"].to_numpy(), h, stop)
    for name in names:
        np.testing.assert_allclose(mine[f"M.{name}"], theirs[name], rtol=0, atol=atol, err_msg=name)


@pytest.mark.parametrize("version", [2, 3])
def test_dahlquist_follows_its_closed_form_within_the_tolerance_it_is_given(tmp_path, fmus, version):
    """x(t) = exp(-t): the error shrinks with the tolerance (so the tolerance reaches CVode)."""
    folder = system(tmp_path, fmus, [component("M", f"Dahlquist{version}")], [], 5.0)
    errors = {}
    for tolerance in (1e-3, 1e-9):
        mine = ours(folder, 0.5, solver_tolerance=tolerance)
        errors[tolerance] = np.max(np.abs(mine["M.x"] - np.exp(-mine["time"])))
    assert errors[1e-9] < 1e-7
    assert errors[1e-3] > 10 * errors[1e-9]


def bouncing_ball(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """h and v of the ball dropped from 1 m, before and after its first two bounces (closed form)."""
    t1 = math.sqrt(2 / G)
    v1 = E * G * t1  # upwards after the first impact
    t2 = t1 + 2 * v1 / G
    v2 = E * v1
    h = np.where(t < t1, 1 - G * t**2 / 2, np.where(t < t2, v1 * (t - t1) - G * (t - t1) ** 2 / 2, 0.0))
    v = np.where(t < t1, -G * t, np.where(t < t2, v1 - G * (t - t1), 0.0))
    later = t >= t2
    h[later] = v2 * (t[later] - t2) - G * (t[later] - t2) ** 2 / 2
    v[later] = v2 - G * (t[later] - t2)
    return h, v


@pytest.mark.parametrize("version", [2, 3])
def test_the_bouncing_ball_bounces_where_the_closed_form_says(tmp_path, fmus, version):
    """Steps of 0.1 s straddle the impacts (0.4515 s, 1.0837 s): the state event is found inside."""
    folder = system(tmp_path, fmus, [component("M", f"BouncingBall{version}")], [], 1.5)
    mine = ours(folder, 0.1, solver_tolerance=1e-10)
    h, v = bouncing_ball(mine["time"].to_numpy())
    np.testing.assert_allclose(mine["M.h"], h, rtol=0, atol=1e-6)
    np.testing.assert_allclose(mine["M.v"], v, rtol=0, atol=1e-6)
    assert mine["M.v"].iloc[5] > 0  # at 0.5 s it is going up again


@pytest.mark.parametrize("h", [0.25, 0.3], ids=["events-on-points", "events-between-points"])
def test_stair_counts_at_each_whole_second(tmp_path, fmus, h):
    """Time events at 1, 2, ... s: at a communication point on one, the value after it."""
    folder = system(tmp_path, fmus, [component("M", "Stair3")], [], 4.0)
    mine = ours(folder, h)
    expected = np.floor(np.round(mine["time"].to_numpy(), 9)) + 1
    np.testing.assert_array_equal(mine["M.counter"], expected)


def test_me_and_cs_mixed_with_inputs_held_over_each_step(tmp_path, fmus):
    """A (ME, FMI 2.0): x' = -x. B (ME, FMI 3.0): x' = -x + u, u = A.x held over each step (Jacobi:
    A's value at the step's start): x_B(t + h) = x_B e^-h + u (1 - e^-h), exactly. T (CS, CToy2):
    x' = u + v with u = A.x, exact for inputs held over a step: x_T(t_n) = h sum of A.x(t_i), i < n."""
    h, stop = 0.1, 2.0
    folder = system(
        tmp_path,
        fmus,
        [
            component("A", "Dahlquist2", "ModelExchange", connector("x", "output")),
            component("B", "Dahlquist3", connectors=connector("u", "input") + connector("x", "output")),
            component("T", "CToy2", connectors=connector("u", "input") + connector("x", "output")),
        ],
        [("A.x", "B.u"), ("A.x", "T.u")],
        stop,
    )
    mine = ours(folder, h, solver_tolerance=1e-10)
    t = mine["time"].to_numpy()
    a = np.exp(-t)
    np.testing.assert_allclose(mine["A.x"], a, rtol=0, atol=1e-8)
    b = [1.0]
    for n in range(len(t) - 1):
        b.append(b[-1] * math.exp(-h) + a[n] * (1 - math.exp(-h)))
    np.testing.assert_allclose(mine["B.x"], b, rtol=0, atol=1e-8)
    routed = mine["A.x"].to_numpy()  # what T was given: its sums are exact to rounding
    np.testing.assert_allclose(
        mine["T.x"], np.concatenate([[0.0], h * np.cumsum(routed[:-1])]), rtol=0, atol=1e-12
    )


@pytest.mark.parametrize(
    "fmu, implementation, message",
    [
        (
            "Dahlquist2",
            "CoSimulation",
            "implementation='CoSimulation', but the FMU offers only ModelExchange",
        ),
        ("CToy2", "ModelExchange", "implementation='ModelExchange', but the FMU offers only CoSimulation"),
        # SSP 1.0 knows no ScheduledExecution: its XSD refuses it
        ("Dahlquist3", "ScheduledExecution", "implementation='ScheduledExecution': value must be one of"),
    ],
)
def test_an_implementation_the_fmu_does_not_offer_is_refused_by_name(
    tmp_path, fmus, fmu, implementation, message
):
    folder = system(tmp_path, fmus, [component("M", fmu, implementation)], [], 1.0)
    with pytest.raises(ConfigurationError, match=message) as error:
        ours(folder, 0.1)
    assert "ssd:Component 'M'" in str(error.value)


@pytest.mark.parametrize(
    "fmu, implementation, code",
    [("Dahlquist2", "ModelExchange", 0), ("Dahlquist3", None, 0), ("CToy2", "ModelExchange", 2)],
)
def test_validate_agrees_with_run_on_the_implementation(tmp_path, fmus, capsys, fmu, implementation, code):
    folder = system(tmp_path, fmus, [component("M", fmu, implementation)], [], 1.0)
    assert main(["validate", str(folder)]) == code
    assert ("offers only CoSimulation" in capsys.readouterr().out) == (code == 2)


def test_implementation_any_and_cosimulation_run_a_cs_fmu_as_before(tmp_path, fmus):
    runs = []
    for implementation in (None, "any", "CoSimulation"):
        folder = system(
            tmp_path / str(implementation), fmus, [component("T", "CToy2", implementation)], [], 1.0
        )
        runs.append(ours(folder, 0.1))
    for other in runs[1:]:
        pd.testing.assert_frame_equal(other, runs[0], check_exact=True)


def test_the_command_line_takes_the_tolerance_and_refuses_a_bad_one(tmp_path, fmus, capsys):
    folder = system(tmp_path, fmus, [component("M", "Dahlquist2")], [], 1.0)
    assert (
        main(
            [
                "run",
                str(folder),
                "--out",
                str(tmp_path / "out"),
                "--step",
                "0.5",
                "--solver-tolerance",
                "1e-9",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert (
        main(["run", str(folder), "--out", str(tmp_path / "bad"), "--step", "0.5", "--solver-tolerance", "2"])
        == 2
    )
    assert "--solver-tolerance: must be between 0 and 1, not 2.0" in capsys.readouterr().err


def binding(values: dict[str, float]) -> str:
    parameters = "".join(
        f'<ssv:Parameter name="{n}"><ssv:Real value="{v!r}"/></ssv:Parameter>' for n, v in values.items()
    )
    return (
        "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        f'version="1.0" name="inline"><ssv:Parameters>{parameters}</ssv:Parameters>'
        "</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
    )


@pytest.mark.parametrize("version", [2, 3])
def test_an_me_fmu_ending_the_simulation_at_an_event_ends_the_run(tmp_path, fmus, version):
    """Stair ends the simulation at its event at t_stop = 2 s, a communication point: the run ends
    there with that point recorded (the count after the event) and a note naming the FMU."""
    text = component("M", f"Stair{version}").replace(
        "</ssd:Component>", binding({"t_stop": 2.0}) + "</ssd:Component>"
    )
    folder = system(tmp_path, fmus, [text], [], 4.0)
    run = run_scenario(ScenarioSpec(folder, step_size=0.5, outputs=Outputs(False, False, False, False)))
    assert run.report.end_time == 2.0
    assert (
        run.report.ended
        == f"M (Stair{version}.fmu) ended the simulation at t = 2 s (CVode: terminateSimulation)"
    )
    frame = run.result.to_pandas().reset_index()
    assert frame["time"].iloc[-1] == 2.0 and frame["M.counter"].iloc[-1] == 3


@pytest.mark.parametrize("version", [2, 3])
def test_a_discrete_input_of_an_me_fmu_changes_in_event_mode(tmp_path, fmus, version):
    """Stair's Integer input increment comes from T (CS, CToy2): j = i + 1 with i = Stair.counter,
    so the count feeds back. Jacobi holds each input over a step; a changed increment reaches the
    ME FMU in event mode at the step's start. The reference: the same loop written out."""
    h, stop = 0.5, 4.0
    integer = '<ssd:Connector name="{}" kind="{}"><ssc:Integer/></ssd:Connector>'
    folder = system(
        tmp_path,
        fmus,
        [
            component("T", "CToy2", connectors=integer.format("i", "input") + integer.format("j", "output")),
            component(
                "M",
                f"Stair{version}",
                connectors=integer.format("increment", "input") + integer.format("counter", "output"),
            ),
        ],
        [("M.counter", "T.i"), ("T.j", "M.increment")],
        stop,
    )
    mine = ours(folder, h)
    counter, j = 1, 2  # after the initialisation sweeps: i = 1, j = 2, increment = 2
    expected = [(counter, j)]
    for n in range(round(stop / h)):
        increment, i = j, counter  # routed from the outputs at t
        t_end = (n + 1) * h
        counter += increment if t_end % 1.0 == 0 else 0  # Stair's event at each whole second
        j = i + 1
        expected.append((counter, j))
    np.testing.assert_array_equal(mine[["M.counter", "T.j"]].to_numpy(), np.array(expected, dtype=float))


@pytest.fixture
def scipy_only(monkeypatch):
    """As where fmpy ships no SUNDIALS for the platform: scipy's BDF integrates."""
    from vtol_cosim.master import ode_solvers

    monkeypatch.setattr(ode_solvers, "cvode_available", lambda: False)


@pytest.mark.parametrize("version", [2, 3])
def test_scipy_stands_in_for_cvode_with_the_same_events(tmp_path, fmus, scipy_only, version):
    """The ball's bounces (state events inside steps) and exp(-t), now by scipy's BDF."""
    folder = system(tmp_path, fmus, [component("M", f"BouncingBall{version}")], [], 1.5)
    mine = ours(folder, 0.1, solver_tolerance=1e-10)
    h, v = bouncing_ball(mine["time"].to_numpy())
    np.testing.assert_allclose(mine["M.h"], h, rtol=0, atol=1e-6)
    np.testing.assert_allclose(mine["M.v"], v, rtol=0, atol=1e-6)
    folder = system(tmp_path / "d", fmus, [component("M", f"Dahlquist{version}")], [], 5.0)
    mine = ours(folder, 0.5, solver_tolerance=1e-10)
    np.testing.assert_allclose(mine["M.x"], np.exp(-mine["time"]), rtol=0, atol=1e-7)


def test_scipy_keeps_stairs_time_events_and_its_end(tmp_path, fmus, scipy_only):
    text = component("M", "Stair3").replace("</ssd:Component>", binding({"t_stop": 3.0}) + "</ssd:Component>")
    run = run_scenario(
        ScenarioSpec(
            system(tmp_path, fmus, [text], [], 4.0),
            step_size=0.3,
            outputs=Outputs(False, False, False, False),
        )
    )
    frame = run.result.to_pandas().reset_index()
    np.testing.assert_array_equal(frame["M.counter"], np.floor(np.round(frame["time"], 9)) + 1)
    assert run.report.ended.endswith("(scipy BDF: terminateSimulation)") and run.report.end_time == 3.0


def test_me_components_roll_back_under_the_adaptive_algorithm(tmp_path, fmus):
    """A (ME) feeds B (ME): the adaptive algorithm rolls steps back (FMU state and the next time
    event restored); A, fed by nothing, still follows exp(-t) at every point it reached."""
    folder = system(
        tmp_path,
        fmus,
        [
            component("A", "Dahlquist2", connectors=connector("x", "output")),
            component("B", "Dahlquist3", connectors=connector("u", "input") + connector("x", "output")),
            component("S", "Stair2"),
        ],
        [("A.x", "B.u")],
        3.0,
    )
    spec = ScenarioSpec(
        folder,
        step_size=0.5,
        algorithm="adaptive",
        solver_tolerance=1e-10,
        outputs=Outputs(False, False, False, False),
    )
    run = run_scenario(spec)
    frame = run.result.to_pandas().reset_index()
    assert re.search(r"[1-9][0-9]* rejected and tried again", run.report.note), run.report.note
    np.testing.assert_allclose(frame["A.x"], np.exp(-frame["time"]), rtol=0, atol=1e-8)
    np.testing.assert_array_equal(frame["S.counter"], np.floor(np.round(frame["time"], 9)) + 1)


def test_an_me_run_continued_from_a_checkpoint_is_the_uninterrupted_one(tmp_path, fmus):
    """The ball and Stair saved at 1 s (FMU states, the next time event) and continued: results.csv
    byte for byte the run's that was never interrupted (a bounce and a time event after 1 s)."""
    folder = system(tmp_path, fmus, [component("B", "BouncingBall3"), component("S", "Stair2")], [], 2.0)
    base = ["run", str(folder), "--step", "0.1"]
    assert main([*base, "--out", str(tmp_path / "whole")]) == 0
    saved = tmp_path / "at1.vck"
    assert (
        main([*base, "--out", str(tmp_path / "a"), "--checkpoint-at", "1", "--checkpoint-out", str(saved)])
        == 0
    )
    assert main([*base, "--out", str(tmp_path / "b"), "--from", str(saved)]) == 0
    whole = (tmp_path / "whole" / "results.csv").read_bytes()
    assert (tmp_path / "b" / "results.csv").read_bytes() == whole and len(whole.splitlines()) == 22


def test_the_binary_of_the_chosen_interface_must_be_there(tmp_path, fmus):
    """CToy2 doctored to declare a model-exchange interface whose binary it lacks: run as ever with
    implementation "any" (co-simulation), refused naming the binary with "ModelExchange"."""
    import zipfile

    doctored = tmp_path / "fmus" / "CToy2.fmu"
    doctored.parent.mkdir(parents=True)
    with zipfile.ZipFile(fmus / "CToy2.fmu") as zin, zipfile.ZipFile(doctored, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(
                    b"<CoSimulation ", b'<ModelExchange modelIdentifier="CToyME"/><CoSimulation '
                )
            zout.writestr(item, data)
    runs = []
    for implementation in ("any", "ModelExchange"):
        folder = system(
            tmp_path / implementation, doctored.parent, [component("T", "CToy2", implementation)], [], 1.0
        )
        try:
            runs.append(ours(folder, 0.5))
        except ConfigurationError as error:
            runs.append(str(error))
    assert len(runs[0]) == 3
    assert "FMU has no binary for this platform (binaries/" in runs[1] and "CToyME" in runs[1]
