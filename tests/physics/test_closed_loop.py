"""Closed loop, zero wind: Trajectory, PayloadRelease and Controller with the Plant, as cores in a small
Jacobi harness and as the four built FMUs through fmpy. The paper's figures: 1.6 m after both stores
go, 0.8 m after one, at least 25 s to recover (Section IV)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from scipy import signal
from vtol_physics.airframe import Airframe, AirframeParameters
from vtol_physics.controller import Controller, ControllerParameters
from vtol_physics.stores import PayloadReleaseParameters, Stores
from vtol_physics.trajectory import Reference, Trajectory

STATE = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
REFERENCE = ("x_ref", "y_ref", "z_ref", "psi_ref", "vx_ref", "vy_ref", "vz_ref", "r_ref")
INERTIA = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
OMEGAS = ("omega1", "omega2", "omega3", "omega4")
NEVER = 1e6


class Hold:
    """A constant reference (the Trajectory core's interface): hover at (x, y, z) heading psi."""

    def __init__(self, x: float = 0.0, y: float = 0.0, z: float = 10.0, psi: float = 0.0) -> None:
        self.reference = Reference(x, y, z, psi, 0.0, 0.0, 0.0, 0.0)

    def at(self, t: float) -> Reference:
        return self.reference


def fly(
    right: float,
    left: float,
    stop: float,
    h: float = 0.01,
    mission=None,
    airframe: AirframeParameters | None = None,
    com_shift: bool = False,
    feedforward: bool = False,
) -> dict[str, np.ndarray]:
    """Jacobi coupling of the cores, as a co-simulation master does it: every component steps from
    t = n h with the others' outputs at t. Columns: time, the Plant state, the reference, the mass, the
    rotor speeds applied. `com_shift`: the stores from their geometry, CoM offset included (the paper's
    model has none); `feedforward`: the controller re-trims for the CoM offset PayloadRelease gives."""
    mission = mission or Trajectory()
    controller = Controller(ControllerParameters(com_feedforward=feedforward))
    plant = Airframe(airframe or AirframeParameters())
    stores = Stores(
        PayloadReleaseParameters(t_release_right=right, t_release_left=left, from_geometry=com_shift)
    )
    ref, phase = mission.at(0.0), stores.at(0.0)
    control = controller.reset(0.0, plant.state, ref, phase)
    rows = []
    for n in range(round(stop / h) + 1):
        t, state = n * h, plant.state
        rows.append(
            [
                t,
                *(getattr(state, s) for s in STATE),
                *(getattr(ref, r) for r in REFERENCE),
                phase.mass,
                *control[:4],
            ]
        )
        if n * h >= stop - 1e-9:
            break
        new_control = controller.update(t, h, state, ref, phase)
        plant.step(
            h,
            omega=control[:4],
            mass=phase.mass,
            inertia=phase.inertia,
            com=(phase.com_x, phase.com_y, phase.com_z),
        )
        control, ref, phase = new_control, mission.at(t + h), stores.at(t + h)
    table = np.array(rows)
    return {name: table[:, i] for i, name in enumerate(("time", *STATE, *REFERENCE, "mass", *OMEGAS))}


def excursion(run: dict[str, np.ndarray], release: float, window: float = 60.0) -> tuple[float, float]:
    """Peak of the altitude error's change after a release [m] and the recovery time [s]: from the
    release until the change stays within 5 % of that peak."""
    t, error = run["time"], run["z"] - run["z_ref"]
    after = (t >= release - 1e-9) & (t <= release + window)
    change = error[after] - error[after][0]
    peak = change[np.argmax(np.abs(change))]
    outside = np.nonzero(np.abs(change) > 0.05 * abs(peak))[0]
    return float(peak), float(t[after][outside[-1]] - release)


def linear_peak(drop: float, mass_after: float) -> float:
    """Peak of the linear altitude drop g / (m s^3 + Kd s^2 + Kp s + Ki) (docs/controller-gains.md)."""
    p = ControllerParameters()
    t = np.linspace(0.0, 60.0, 60001)
    return float(signal.impulse(signal.lti([drop * p.g], [mass_after, p.Kd_t, p.Kp_t, p.Ki_t]), T=t)[1].max())


@pytest.fixture(scope="module")
def simultaneous() -> dict[str, np.ndarray]:
    return fly(200.0, 200.0, 300.0)


@pytest.fixture(scope="module")
def staggered() -> dict[str, np.ndarray]:
    return fly(100.0, 200.0, 300.0)


def test_hover_holds_at_the_nominal_mass() -> None:
    """At 10 m with the take-off mass the controller expects: a minute of hover without drift
    (1e-9 m, 1e-12 rad: the equilibrium is exact, only rounding is left)."""
    run = fly(NEVER, NEVER, 60.0, mission=Hold(), airframe=AirframeParameters(z0=10.0))
    for name in ("x", "y"):
        assert np.abs(run[name]).max() < 1e-9
    assert np.abs(run["z"] - 10.0).max() < 1e-9
    for name in ("phi", "theta", "psi"):
        assert np.abs(run[name]).max() < 1e-12


@pytest.mark.slow
def test_the_mission_is_tracked_without_wind() -> None:
    """No release, 300 s: position RMSE (3-D) below 0.1 m over the flight, below 3 cm from 30 s on (the
    take-off's 1 m/s climb from rest leads the altitude by up to 0.22 m); heading within 0.5 mrad."""
    run = fly(NEVER, NEVER, 300.0)
    error = np.sqrt(
        (run["x"] - run["x_ref"]) ** 2 + (run["y"] - run["y_ref"]) ** 2 + (run["z"] - run["z_ref"]) ** 2
    )
    assert np.sqrt(np.mean(error**2)) < 0.1
    assert np.sqrt(np.mean(error[run["time"] >= 30.0] ** 2)) < 0.03
    assert error.max() < 0.3
    assert np.abs(run["psi"] - run["psi_ref"]).max() < 5e-4
    assert run["z"][run["time"] >= 180.0].min() > 29.9  # on the circle at its altitude


@pytest.mark.slow
def test_simultaneous_release_altitude_excursion_and_recovery(simultaneous: dict[str, np.ndarray]) -> None:
    """Both stores at 200 s: the aircraft rises 1.6 m within 15 % (the paper's Fig. 6), as the linear
    analysis predicts within 1 %, and needs at least the paper's 25 s to recover (5 % band)."""
    peak, recovery = excursion(simultaneous, 200.0)
    assert peak == pytest.approx(1.6, rel=0.15)
    assert peak == pytest.approx(linear_peak(8.0, 32.47), rel=0.01)
    assert 25.0 <= recovery <= 40.0
    masses = simultaneous["mass"]
    assert masses[0] == pytest.approx(40.47) and masses[-1] == pytest.approx(32.47)


@pytest.mark.parametrize("release, mass_after", [(100.0, 36.47), (200.0, 32.47)])
@pytest.mark.slow
def test_staggered_releases_each_give_the_papers_0_8_m(
    staggered: dict[str, np.ndarray], release: float, mass_after: float
) -> None:
    """Right store at 100 s (during the climb), left at 200 s (on the circle): 0.8 m within 15 % each
    (the paper's Fig. 7), the linear prediction within 1 %, recovery at least 25 s."""
    peak, recovery = excursion(staggered, release)
    assert peak == pytest.approx(0.8, rel=0.15)
    assert peak == pytest.approx(linear_peak(4.0, mass_after), rel=0.01)
    assert 25.0 <= recovery <= 40.0


def test_left_and_right_single_releases_are_mirror_images() -> None:
    """A move to (1, +-0.5, 10) m turning to +-0.3 rad, one store gone at 5 s on the way: releasing the
    other store and mirroring the move mirrors the whole flight about the xz plane (y, roll, yaw and
    their rates change sign; x, z, pitch do not), to rounding (1e-12)."""
    start = AirframeParameters(z0=10.0)
    right = fly(5.0, NEVER, 30.0, mission=Hold(1.0, 0.5, 10.0, 0.3), airframe=start)
    left = fly(NEVER, 5.0, 30.0, mission=Hold(1.0, -0.5, 10.0, -0.3), airframe=start)
    for name, sign in (
        ("x", 1),
        ("z", 1),
        ("theta", 1),
        ("q", 1),
        ("y", -1),
        ("phi", -1),
        ("psi", -1),
        ("p", -1),
        ("r", -1),
    ):
        np.testing.assert_allclose(left[name], sign * right[name], rtol=0, atol=1e-12, err_msg=name)
    # the phase matters far beyond that tolerance: with both stores gone the roll differs by ~1e-4 rad
    moving = fly(5.0, 5.0, 30.0, mission=Hold(1.0, 0.5, 10.0, 0.3), airframe=start)
    assert np.abs(right["phi"] - moving["phi"]).max() > 1e-5


@pytest.mark.slow
def test_with_the_com_shift_the_published_gains_would_lose_the_aircraft() -> None:
    """docs/stores.md: one store's 7.9 cm lateral CoM shift puts m g b = 28 N m on a roll loop of
    Ixx_nom Kp_r = 25 N m/rad stiffness; quasi-statically 1.1 rad. Connected, the roll passes 0.5 rad
    within 5 s of the 100 s release; as the paper models it (no CoM offset) it stays below 10 mrad."""
    shifted = fly(100.0, 200.0, 105.0, com_shift=True)
    after = shifted["time"] > 100.0
    assert np.abs(shifted["phi"][after]).max() > 0.5
    assert np.abs(fly(100.0, 200.0, 105.0)["phi"]).max() < 0.01


def test_the_uncompensated_physical_release_is_lost_as_the_review_measured() -> None:
    """With the CoM shift and the paper's controller the roll passes 0.5 rad 3.1 s after the 100 s release
    (the review: 103.1 s), the rotors saturate at both limits and the aircraft hits the ground at 107 s."""
    run = fly(100.0, 200.0, 110.0, com_shift=True)
    t, after = run["time"], run["time"] > 100.0
    assert t[np.nonzero(np.abs(run["phi"]) > 0.5)[0][0]] - 100.0 == pytest.approx(3.1, abs=0.3)
    assert t[np.nonzero(after & (run["z"] <= 0.0))[0][0]] == pytest.approx(107.1, abs=0.5)
    speeds = np.array([run[name][after] for name in OMEGAS])
    assert speeds.min() == 0.0 and speeds.max() == ControllerParameters().omega_max


@pytest.mark.slow
def test_in_the_papers_model_a_release_hardly_moves_the_attitude(staggered: dict[str, np.ndarray]) -> None:
    """Rotor forces about the CoM, only the tensor changes: against the flight that keeps its stores, roll
    and pitch change by less than 3e-5 rad in the 10 s after each release (the review: <= 1e-5 rad)."""
    kept = fly(NEVER, NEVER, 215.0)
    t = kept["time"]
    for release in (100.0, 200.0):
        window = (t >= release) & (t <= release + 10.0)
        for name in ("phi", "theta"):
            change = np.abs(staggered[name][: len(t)][window] - kept[name][window]).max()
            assert change < 3e-5, (release, name)


@pytest.fixture(scope="module")
def physical() -> dict[str, np.ndarray]:
    """The staggered flight with the CoM shift and the release-aware trim."""
    return fly(100.0, 200.0, 300.0, com_shift=True, feedforward=True)


@pytest.mark.parametrize("release", [100.0, 200.0])
@pytest.mark.slow
def test_release_aware_trim_flies_the_physical_staggered_flight(
    physical: dict[str, np.ndarray], staggered: dict[str, np.ndarray], release: float
) -> None:
    """The trimmed allocation cancels the CoM moment from the step after PayloadRelease shows it: roll
    and pitch differ from the paper's flight by under 5 mrad (the one uncancelled 10 ms step and the new
    tensor), more than the paper model's 1e-5 rad; the altitude excursion is the paper's within 0.1 %;
    the rotor speeds stay inside 7-10.5 rad/s, far from the limits 0 and 13 rad/s."""
    t = physical["time"]
    window = (t >= release) & (t < release + 60.0)
    for name in ("phi", "theta"):
        response = np.abs(physical[name][window] - staggered[name][window]).max()
        assert 1e-3 < response < 5e-3, name
    assert excursion(physical, release)[0] == pytest.approx(excursion(staggered, release)[0], rel=1e-3)
    speeds = np.array([physical[name][t >= 90.0] for name in OMEGAS])
    assert 7.0 < speeds.min() and speeds.max() < 10.5


# -- the four built FMUs through fmpy ------------------------------------------------------------------
class Slave:
    """One built FMU over FMU2Slave, variables by name."""

    def __init__(self, fmu: Path, unzipped: Path, parameters: dict[str, float]) -> None:
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        identifier = md.coSimulation.modelIdentifier
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=str(unzipped),
            modelIdentifier=identifier,
            instanceName=identifier,
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        for name, value in parameters.items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.enterInitializationMode()

    def get(self, names) -> list[float]:
        return self.fmu.getReal([self.vr[n] for n in names])

    def set(self, names, values) -> None:
        self.fmu.setReal([self.vr[n] for n in names], list(values))

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def test_the_built_fmus_fly_the_core_harness_flight(unzipped_fmu) -> None:
    """Trajectory, PayloadRelease, Controller and Plant FMUs in a hand-written Jacobi loop with 10 ms
    steps for 40 s, the right store at 25 s and the left at 32 s: every Plant output equals the core
    harness's (same arithmetic, same coupling: 1e-12)."""
    schedule = {"t_release_right": 25.0, "t_release_left": 32.0}
    trajectory = Slave(*unzipped_fmu("Trajectory"), {})
    stores = Slave(*unzipped_fmu("PayloadRelease"), schedule)
    controller = Slave(*unzipped_fmu("Controller"), {})
    plant = Slave(*unzipped_fmu("Plant"), {})
    slaves = (trajectory, stores, controller, plant)

    def exchange() -> None:
        controller.set(STATE + REFERENCE, plant.get(STATE) + trajectory.get(REFERENCE))
        plant.set(("mass", *INERTIA, *OMEGAS), stores.get(("mass", *INERTIA)) + controller.get(OMEGAS))

    controller.set(STATE + REFERENCE, plant.get(STATE) + trajectory.get(REFERENCE))
    for slave in slaves:
        slave.fmu.exitInitializationMode()
    h, steps, rows = 0.01, 4000, []
    for n in range(steps):
        exchange()
        rows.append(plant.get(STATE))
        for slave in slaves:
            slave.fmu.doStep(n * h, h)
    rows.append(plant.get(STATE))
    for slave in slaves:
        slave.close()
    core = fly(schedule["t_release_right"], schedule["t_release_left"], steps * h)
    fmus = np.array(rows)
    for i, name in enumerate(STATE):
        np.testing.assert_allclose(fmus[:, i], core[name], rtol=0, atol=1e-12, err_msg=name)
    assert math.isclose(core["mass"][-1], 32.47) and core["z"][-1] > 10.0  # flown through both releases
