"""PayloadRelease core: release phases, Eq. 21, the mirror phase and the computed (parallel-axis) mode."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares
from vtol_physics.stores import (
    EQ21_BOTH,
    EQ21_LEFT_ONLY,
    EQ21_NONE,
    PayloadReleaseParameters,
    Stores,
    mirrored,
    store_phase,
)

TABLE = {(True, True): EQ21_BOTH, (True, False): EQ21_LEFT_ONLY, (False, False): EQ21_NONE}
MASSES = {(True, True): 40.47, (True, False): 36.47, (False, True): 36.47, (False, False): 32.47}  # Table 1


def phases_over(stores: Stores, h: float, stop: float = 300.0) -> list[tuple[int, tuple[bool, bool]]]:
    """(first step index n, attached stores) of each phase met at the communication points t = n h."""
    changes = []
    for n in range(round(stop / h) + 1):
        attached = stores.attached(n * h)
        if not changes or changes[-1][1] != attached:
            changes.append((n, attached))
    return changes


@pytest.mark.parametrize("h", [0.01, 0.003, 0.1, 0.007])
def test_simultaneous_release_at_the_first_point_at_or_after_200_s(h: float) -> None:
    stores = Stores(PayloadReleaseParameters(t_release_left=200.0, t_release_right=200.0))
    first = math.ceil(round(200.0 / h, 6))  # the first n with n h >= 200 s (exact at 200 for h = 0.01, 0.1)
    assert phases_over(stores, h) == [(0, (True, True)), (first, (False, False))]


@pytest.mark.parametrize("h", [0.01, 0.003])
def test_staggered_schedule_right_at_100_s_left_at_200_s(h: float) -> None:
    stores = Stores(PayloadReleaseParameters(t_release_right=100.0, t_release_left=200.0))
    assert phases_over(stores, h) == [
        (0, (True, True)),
        (math.ceil(round(100.0 / h, 6)), (True, False)),
        (math.ceil(round(200.0 / h, 6)), (False, False)),
    ]


def test_masses_and_tabulated_eq21_entries_in_every_phase() -> None:
    """Tabulated mode: Eq. 8 masses of Table 1 and Eq. 21 entries exactly (tolerance 0: copied numbers)."""
    stores = Stores(PayloadReleaseParameters(t_release_right=100.0, t_release_left=200.0))
    for t, key in ((0.0, (True, True)), (150.0, (True, False)), (250.0, (False, False))):
        phase = stores.at(t)
        assert (phase.left_attached, phase.right_attached) == key
        assert phase.mass == pytest.approx(MASSES[key], abs=1e-12)
        assert phase.inertia == TABLE[key]


def test_mirror_case_left_first_flips_ixy_and_iyz_and_the_lateral_com() -> None:
    """Left at 100 s, right at 200 s: the right store alone is the xz-plane mirror of Eq. 21's left phase
    (and, from the geometry, so is its CoM offset)."""
    stores = Stores(PayloadReleaseParameters(t_release_left=100.0, t_release_right=200.0))
    right_only = stores.at(150.0)
    assert (right_only.left_attached, right_only.right_attached) == (False, True)
    assert right_only.mass == pytest.approx(36.47, abs=1e-12)
    ixx, iyy, izz, ixy, ixz, iyz = EQ21_LEFT_ONLY
    assert right_only.inertia == (ixx, iyy, izz, -ixy, ixz, -iyz)
    geometric = Stores(PayloadReleaseParameters(from_geometry=True))
    right_com, left_com = geometric.phase(False, True), geometric.phase(True, False)
    assert (right_com.com_x, right_com.com_y, right_com.com_z) == (
        left_com.com_x,
        -left_com.com_y,
        left_com.com_z,
    )
    assert left_com.com_y > 0.0  # the CoM moves towards the store that remains (left: body +y)


def test_the_papers_model_has_no_com_offset_in_any_phase() -> None:
    """Tabulated mode: Eq. 21's tensors are about the CoM and the rotors symmetric about it."""
    stores = Stores(PayloadReleaseParameters())
    for left in (True, False):
        for right in (True, False):
            phase = stores.phase(left, right)
            assert (phase.com_x, phase.com_y, phase.com_z) == (0.0, 0.0, 0.0)


def test_a_release_time_past_the_stop_time_means_never() -> None:
    stores = Stores(PayloadReleaseParameters(t_release_left=1e9, t_release_right=math.inf))
    assert phases_over(stores, 0.01) == [(0, (True, True))]


def test_a_release_time_at_or_before_the_start_is_already_released_there() -> None:
    stores = Stores(PayloadReleaseParameters(t_release_left=-1.0, t_release_right=0.0))
    assert stores.attached(0.0) == (False, False)


# -- computed mode ------------------------------------------------------------------------------------
COMPUTED = PayloadReleaseParameters(from_geometry=True)


def as_matrix(entries) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = entries
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def point_cloud(mass: float, centre, inertia) -> tuple[np.ndarray, np.ndarray]:
    """Six equal point masses at +-a_k along the principal axes of `inertia` about `centre`: a body
    with exactly this mass, CoM and inertia, whose tensor we then take from the definition."""
    tensor = as_matrix(inertia)
    second_moments = 0.5 * np.trace(tensor) * np.eye(3) - tensor  # integral of r r^T dm
    values, vectors = np.linalg.eigh(second_moments)
    offsets = [
        sign * math.sqrt(3.0 * max(v, 0.0) / mass) * vectors[:, k]
        for k, v in enumerate(values)
        for sign in (1.0, -1.0)
    ]
    return np.full(6, mass / 6.0), np.asarray(centre) + np.array(offsets)


def inertia_by_definition(masses: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CoM and the inertia matrix about it, summed point by point: I = sum m (|d|^2 E - d d^T)."""
    com = masses @ points / masses.sum()
    d = points - com
    tensor = sum(m * (di @ di * np.eye(3) - np.outer(di, di)) for m, di in zip(masses, d))
    return com, tensor


def phase_cloud(p: PayloadReleaseParameters, left: bool, right: bool) -> tuple[np.ndarray, np.ndarray]:
    """Masses and positions of point clouds standing in for the bare airframe and the attached stores."""
    parts = [point_cloud(p.m_uav, (0, 0, 0), (p.bare_Ixx, p.bare_Iyy, p.bare_Izz, 0, p.bare_Ixz, 0))]
    own = (p.store_Ixx, p.store_Iyy, p.store_Izz, 0, 0, 0)
    if left:
        parts.append(point_cloud(p.m_missile_left, (p.store_x, p.store_y, p.store_z), own))
    if right:
        parts.append(point_cloud(p.m_missile_right, (p.store_x, -p.store_y, p.store_z), own))
    return np.concatenate([m for m, _ in parts]), np.concatenate([x for _, x in parts])


@pytest.mark.parametrize("left, right", [(True, True), (True, False), (False, True), (False, False)])
def test_computed_mode_equals_the_tensor_of_an_equivalent_point_cloud(left: bool, right: bool) -> None:
    """The parallel-axis result against the definition, summed over point clouds with the same mass,
    CoM and inertia per part (independent of the parallel-axis formula); tolerance 1e-12 relative."""
    masses, points = phase_cloud(COMPUTED, left, right)
    com, tensor = inertia_by_definition(masses, points)
    reference, _ = inertia_by_definition(*phase_cloud(COMPUTED, True, True))
    phase = store_phase(COMPUTED, left, right)
    np.testing.assert_allclose(as_matrix(phase.inertia), tensor, rtol=0, atol=1e-12 * np.abs(tensor).max())
    np.testing.assert_allclose((phase.com_x, phase.com_y, phase.com_z), com - reference, rtol=0, atol=1e-14)
    assert phase.mass == pytest.approx(masses.sum(), rel=1e-15)


def test_computed_mode_mirrors_exactly_about_the_xz_plane() -> None:
    stores = Stores(COMPUTED)
    assert stores.phase(False, True).inertia == mirrored(stores.phase(True, False).inertia)
    assert stores.phase(True, True).Ixy == 0.0 and stores.phase(True, True).Iyz == 0.0


def test_computed_mode_reproduces_eq21_within_the_stated_tolerance() -> None:
    """docs/stores.md: every entry of the three tensors within 0.19 kg m^2 (the least-squares optimum
    leaves 0.181 at worst, which no geometry can avoid), every moment within 1.8 %, the one-store
    Ixy within 1 % and Iyz within 13 %, and every off-diagonal entry with the table's sign."""
    stores = Stores(COMPUTED)
    for key, table in TABLE.items():
        computed = stores.phase(*key).inertia
        for name, c, t in zip(("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"), computed, table):
            assert abs(c - t) <= 0.19, (key, name, c, t)
            if name in ("Ixx", "Iyy", "Izz"):
                assert abs(c - t) <= 0.018 * t, (key, name, c, t)
            assert np.sign(round(c, 6)) == np.sign(t), (key, name, c, t)
    one = stores.phase(True, False)
    assert one.Ixy == pytest.approx(EQ21_LEFT_ONLY[3], rel=0.01)
    assert one.Iyz == pytest.approx(EQ21_LEFT_ONLY[5], rel=0.13)


def fit_parameters(x: np.ndarray) -> PayloadReleaseParameters:
    """Geometry from the fit vector: the bare airframe by its second moments (always physical),
    the left store's position, and the store as a body of revolution along x."""
    sxx, syy, szz, correlation, a, b, c, own_axial, own_transverse = x
    return PayloadReleaseParameters(
        from_geometry=True,
        bare_Ixx=syy + szz,
        bare_Iyy=sxx + szz,
        bare_Izz=sxx + syy,
        bare_Ixz=-correlation * math.sqrt(sxx * szz),
        store_x=a,
        store_y=b,
        store_z=c,
        store_Ixx=own_axial,
        store_Iyy=own_transverse,
        store_Izz=own_transverse,
    )


def residuals(params: PayloadReleaseParameters) -> np.ndarray:
    return np.concatenate(
        [np.subtract(store_phase(params, *key).inertia, table) for key, table in TABLE.items()]
    )


def test_default_geometry_is_the_least_squares_fit_to_eq21() -> None:
    """Refit from a different start with scipy: the defaults' sum of squares is within 0.1 % of the
    optimum (they are that optimum rounded to 0.1 mm and 1e-4 kg m^2), and no geometry does better."""
    start = np.array([1.0, 7.0, 0.05, 0.0, -0.3, 0.6, -0.2, 0.02, 0.1])
    bounds = ([0, 0, 0, -1, -2, 0, -1, 0, 0], [20, 20, 5, 1, 2, 2, 1, 1, 1])
    fit = least_squares(lambda x: residuals(fit_parameters(x)), start, bounds=bounds, xtol=1e-12, ftol=1e-12)
    optimum = float(np.sum(fit.fun**2))
    defaults = float(np.sum(residuals(COMPUTED) ** 2))
    assert optimum <= defaults <= 1.001 * optimum
    best = fit_parameters(fit.x)
    for name in ("store_x", "store_y", "store_z"):
        assert getattr(best, name) == pytest.approx(getattr(COMPUTED, name), abs=2e-3), name


def test_no_store_geometry_can_match_eq21_exactly() -> None:
    """docs/stores.md, the identity behind the tolerance: with two mirror-image stores of mass m at
    (a, +-b, c), D2 - 2 D1 (tensor increments over the bare airframe, two stores vs one) has
    yy = -(2 mu1 - mu2)(a^2 + c^2), whatever the stores' own inertia. Eq. 21 gives 0 there, which would
    need a = c = 0 and so Ixy = Iyz = 0 in the one-store phase, where the table has 0.34 and 0.18."""
    m, m0 = 4.0, 32.47
    mu1, mu2 = m * m0 / (m0 + m), 2 * m * m0 / (m0 + 2 * m)
    generator = np.random.default_rng(7)
    for _ in range(5):
        a, b, c = generator.uniform(-1, 1, 3)
        params = PayloadReleaseParameters(from_geometry=True, store_x=a, store_y=b, store_z=c)
        d2 = np.subtract(store_phase(params, True, True).inertia, store_phase(params, False, False).inertia)
        d1 = np.subtract(store_phase(params, True, False).inertia, store_phase(params, False, False).inertia)
        assert d2[1] - 2 * d1[1] == pytest.approx(-(2 * mu1 - mu2) * (a * a + c * c), abs=1e-12)
    table_d2 = np.subtract(EQ21_BOTH, EQ21_NONE)
    table_d1 = np.subtract(EQ21_LEFT_ONLY, EQ21_NONE)
    assert abs(table_d2[1] - 2 * table_d1[1]) < 1e-4  # 0.4350 - 2 * 0.2175: zero to the printed digits
    a_squared_plus_c_squared_max = 1e-4 / (2 * mu1 - mu2)
    # |Ixy| = mu1 |a b| with |b| <= 1 m would then be at most:
    assert mu1 * math.sqrt(a_squared_plus_c_squared_max) < EQ21_LEFT_ONLY[3] / 5


@pytest.mark.parametrize(
    "change, message",
    [
        ({"m_uav": 0.0}, "m_uav must be > 0 kg"),
        ({"m_missile_left": -1.0}, "m_missile_left must be >= 0 kg"),
        ({"t_release_right": math.nan}, "t_release_right must be a time"),
        ({"store_Ixx": 1.0}, "store inertia"),
        ({"bare_Izz": 20.0}, "bare_I"),
        ({"store_y": math.inf}, "store_y must be finite"),
    ],
)
def test_bad_parameters_are_refused_with_their_name(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PayloadReleaseParameters(**change)
