"""`vtol_cosim.Simulation`: stepped to T it is `run(stop=T)` bit for bit; observers, get/set against
the CToy's closed form (x(t + h) = x(t) + h (u + v) for inputs held over the step), the whole
system's state exported and imported."""

from __future__ import annotations

import numpy as np
import pytest
import vtol_cosim
from performance.test_results import REFERENCE, STOP, archive  # noqa: F401 (fixture)
from vtol_cosim.cli import main
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.master.checkpoint_file import read_checkpoint, write_checkpoint

RELEASES = {"PayloadRelease.t_release_right": 1.005, "PayloadRelease.t_release_left": 2.5}


def test_stepping_to_the_stop_flies_the_reference_and_equals_run(archive):  # noqa: F811
    with np.load(REFERENCE) as data:
        time, values = data["jacobi_time"], data["jacobi_values"]
    seen: list[float] = []
    with vtol_cosim.Simulation(archive, stop=STOP, parameters=RELEASES) as sim:
        sim.add_observer(seen.append)
        sim.initialize()
        assert sim.time == 0.0
        points = [sim.step() for _ in range(10)]
        assert points == pytest.approx([0.01 * n for n in range(1, 11)], abs=1e-15)
        assert sim.simulate_until(1.5) == 1.5
        assert sim.simulate_until(STOP) == STOP
        recorded = sim.result
    assert np.array_equal(recorded.time, time) and np.array_equal(recorded.values, values)
    assert seen == time.tolist()  # called at every communication point, the start and 1.005 s included
    with pytest.raises(RuntimeError, match="initialize"):
        sim.get("Plant.z")  # the FMUs are freed


def test_simulating_part_of_a_longer_run_equals_the_shorter_run(archive):  # noqa: F811
    """A Simulation set up to 3 s and stopped at 2 s is the run to 2 s (the stop time given to the
    FMUs at setup changes nothing) - also stepped past an event between grid points."""
    short = vtol_cosim.run(archive, stop=2.0, parameters=RELEASES)
    with vtol_cosim.Simulation(archive, stop=3.0, parameters=RELEASES) as sim:
        sim.initialize()
        sim.simulate_until(1.0)
        assert sim.step() == 1.005  # the event time, between the grid points 1.0 and 1.01
        sim.simulate_until(2.0)
        assert sim.get("Plant.z") == short["Plant.z"][-1]
        assert np.array_equal(sim.result.values, short.recording.values)


def test_get_and_set_follow_the_closed_form(ring):
    """A.x(t + h) = A.x(t) + h (u + A.v), with u the input A stepped with: what get("A.u") reads
    at t + h (an observer; Jacobi routes anew only for the next step). Setting the unconnected input
    A.v half-way changes the slope from there on."""
    h = 0.01  # the ring's SSD gives no step: the default
    with vtol_cosim.Simulation(ring) as sim:
        inputs: list[tuple[float, float]] = []
        sim.add_observer(lambda t: inputs.append((sim.get("A.x"), sim.get("A.u"))))
        sim.initialize()
        sim.simulate_until(0.5)
        sim.set("A.v", 1.0)
        sim.simulate_until(1.0)
        assert sim.get("A.j") == sim.get("A.i") + 1 and isinstance(sim.get("A.c"), bool)
        with pytest.raises(ConfigurationError, match=r"^name: 'A.u' is a connected input"):
            sim.set("A.u", 1.0)
        with pytest.raises(ConfigurationError, match=r"^name: no output or connected input 'A.k'"):
            sim.get("A.k")
        with pytest.raises(ConfigurationError, match=r"A.k is a fixed parameter: it can be set only"):
            sim.set("A.k", 2.0)  # a fixed parameter, after initialisation
    x, u = np.array(inputs).T
    v = np.where(np.arange(len(x) - 1) < 50, 0.25, 1.0)
    assert len(x) == 101
    np.testing.assert_allclose(x[1:], x[:-1] + h * (u[1:] + v), rtol=1e-14, atol=1e-15)


def test_the_exported_state_takes_the_system_back_and_into_another_simulation(archive):  # noqa: F811
    with vtol_cosim.Simulation(archive, stop=2.0, parameters=RELEASES) as sim:
        sim.initialize()
        sim.simulate_until(0.5)
        state = sim.export_state()
        sim.simulate_until(2.0)
        first = sim.result
        sim.import_state(state)
        assert sim.time == 0.5 and len(sim.result.time) == len(state.rows) == 51
        sim.simulate_until(2.0)
        assert np.array_equal(sim.result.values, first.values)
        assert sim.report.communication_points == len(first.time) and sim.report.grid_steps == 200
    with vtol_cosim.Simulation(archive, stop=2.0, parameters=RELEASES) as other:
        other.initialize()
        other.import_state(state)
        other.simulate_until(2.0)
        assert np.array_equal(other.result.values, first.values)
        assert np.array_equal(other.result.time, first.time)


def test_wrong_calls_are_refused_in_one_line(ring, archive):  # noqa: F811
    with vtol_cosim.Simulation(ring) as sim:
        with pytest.raises(RuntimeError, match=r"initialize\(\) first"):
            sim.step()
        sim.initialize()
        with pytest.raises(RuntimeError, match="initialised already"):
            sim.initialize()
        sim.simulate_until(0.3)
        for t in (0.2, 1.5, float("nan"), "1"):
            with pytest.raises(ConfigurationError, match=r"^t: "):
                sim.simulate_until(t)  # type: ignore[arg-type]
        with pytest.raises(ConfigurationError, match=r"^A \(CToy3.fmu\) cannot serialise its FMU state"):
            sim.export_state()  # CToy declares no FMU state
        with pytest.raises(ConfigurationError, match=r"^callback: not callable"):
            sim.add_observer(3)  # type: ignore[arg-type]
        sim.simulate_until(1.0)
        with pytest.raises(ConfigurationError, match="at its stop time"):
            sim.step()
    with vtol_cosim.Simulation(archive, stop=0.5, algorithm="adaptive") as adaptive:
        adaptive.initialize()
        with pytest.raises(ConfigurationError, match=r"^algorithm: adaptive chooses its own"):
            adaptive.simulate_until(0.2)
        assert adaptive.simulate_until(0.5) == 0.5


def test_a_state_is_a_checkpoint_file_both_ways(archive, tmp_path):  # noqa: F811
    """The command's checkpoint continues in a Simulation, and a Simulation's state written to a
    file continues with `--from`: each the uninterrupted flight bit for bit."""
    whole = vtol_cosim.run(archive, stop=2.0, parameters=RELEASES)
    flags = ["--set", "PayloadRelease.t_release_right=1.005", "--set", "PayloadRelease.t_release_left=2.5"]
    saved = tmp_path / "at_1.vck"
    command = ["run", str(archive), "--stop", "2", "--processes", "1", *flags]
    assert (
        main([*command, "--out", str(tmp_path / "a"), "--checkpoint-at", "1", "--checkpoint-out", str(saved)])
        == 0
    )
    with vtol_cosim.Simulation(archive, stop=2.0, parameters=RELEASES) as sim:
        sim.initialize()
        sim.import_state(read_checkpoint(saved))
        assert sim.time == 1.0
        sim.simulate_until(2.0)
        assert np.array_equal(sim.result.values, whole.recording.values)
        sim.import_state(read_checkpoint(saved))
        sim.simulate_until(1.5)
        write_checkpoint(tmp_path / "at_1.5.vck", sim.export_state())
    assert main([*command, "--out", str(tmp_path / "b"), "--from", str(tmp_path / "at_1.5.vck")]) == 0
    rows = np.loadtxt(tmp_path / "b" / "results.csv", delimiter=",", skiprows=1)
    assert np.array_equal(rows[:, 1:], whole.recording.values) and np.array_equal(rows[:, 0], whole.time)
    with vtol_cosim.Simulation(archive, stop=2.0, step=0.005, parameters=RELEASES) as other:
        other.initialize()
        with pytest.raises(ConfigurationError, match=r"^state: not a state of this system"):
            other.import_state(read_checkpoint(saved))  # another step


def test_an_fmu_that_ends_the_simulation_ends_it(ring):
    """CToy B ends the simulation once a step reaches t_end = 0.35 s (FMI 2.0 fmi2Terminated): that
    step is completed, and the simulation goes no further."""
    with vtol_cosim.Simulation(ring, parameters={"B.t_end": 0.35}) as sim:
        sim.initialize()
        assert sim.simulate_until(1.0) == pytest.approx(0.35, abs=1e-12) and sim.ended is not None
        assert sim.ended.startswith("B (CToy2.fmu) ended the simulation at t = 0.35 s")
        assert sim.result.time[-1] == sim.time and len(sim.result.time) == 36
        with pytest.raises(RuntimeError, match="the simulation has ended: B"):
            sim.step()
