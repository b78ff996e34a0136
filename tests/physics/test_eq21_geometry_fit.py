"""How far Eq. 21 is from every family of store geometries: the least-squares best fit and its residual.

Each family is a physical mass distribution with free parameters: the bare airframe (32.47 kg, either
Eq. 21's no-store tensor or any body symmetric about the xz plane, by its second moments), and two
4 kg stores (point masses, slender bodies of revolution along x, or bodies of any second moments with
their principal axes tilted in the xz plane), on mirror-image pylons or on two independent ones. The
tensors of the three tabulated phases (both, left only, none) follow from the parallel-axis theorem
(`vtol_physics.stores`), and `scipy.optimize.least_squares` fits them to Eq. 21's 18 entries from
several seeded starts. docs/stores.md prints the table `python tests/physics/test_eq21_geometry_fit.py` makes;
the test below recomputes it and checks the page against it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import least_squares
from vtol_physics.stores import EQ21_BOTH, EQ21_LEFT_ONLY, EQ21_NONE, centre_of_mass, parallel_axis_inertia

STORES_MD = Path(__file__).parents[2] / "docs" / "stores.md"
M_BARE, M_STORE = 32.47, 4.0
PHASES = {"both": (True, True), "left only": (True, False), "none": (False, False)}
TABLE = {"both": EQ21_BOTH, "left only": EQ21_LEFT_ONLY, "none": EQ21_NONE}
ENTRIES = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
NO_INERTIA = (0.0,) * 6
PRINTED_PRECISION = 5e-5  # kg m^2: Eq. 21 is printed to four decimals
STARTS = 12

Entries = tuple[float, float, float, float, float, float]
Layout = tuple[Entries, tuple[float, ...], tuple[float, ...], Entries, Entries]  # bare, left, right, own l/r


def body(sxx: float, syy: float, szz: float, correlation: float) -> Entries:
    """Matrix entries of a body symmetric about the xz plane from its second moments (always physical)."""
    return (syy + szz, sxx + szz, sxx + syy, 0.0, -correlation * math.sqrt(sxx * szz), 0.0)


def slender(axial_fraction: float, transverse: float) -> Entries:
    """A body of revolution along x: Iyy = Izz, Ixx at most twice that."""
    return (2.0 * transverse * axial_fraction, transverse, transverse, 0.0, 0.0, 0.0)


def mirrored(entries: Entries) -> Entries:
    ixx, iyy, izz, ixy, ixz, iyz = entries
    return (ixx, iyy, izz, -ixy, ixz, -iyz)


def mirror_pylons(x) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return (x[0], x[1], x[2]), (x[0], -x[1], x[2])


@dataclass(frozen=True)
class Family:
    """A family of geometries: its parameter bounds and the layout a parameter vector gives."""

    name: str
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    layout: Callable[[np.ndarray], Layout]
    products_of_inertia: bool = False  # read Eq. 21's off-diagonal entries as +integral(x y dm)


PYLON = ((-2.0, 0.0, -1.0), (2.0, 2.0, 1.0))  # m: left pylon, anywhere on the left
RIGHT_PYLON = ((-2.0, -2.0, -1.0), (2.0, 0.0, 1.0))
BARE = ((0.0, 0.0, 0.0, -1.0), (20.0, 20.0, 5.0, 1.0))  # second moments [kg m^2], xz correlation
SLENDER = ((0.0, 0.0), (1.0, 1.0))
STORE_BODY = ((0.0, 0.0, 0.0, -1.0), (1.0, 1.0, 1.0, 1.0))  # a 4 kg store up to 1.7 m along any axis


def _family(name: str, parts, layout, products_of_inertia: bool = False) -> Family:
    return Family(
        name,
        tuple(v for low, _ in parts for v in low),
        tuple(v for _, up in parts for v in up),
        layout,
        products_of_inertia,
    )


FAMILIES = (
    _family(
        "point stores, mirror pylons, bare airframe = Eq. 21 none",
        (PYLON,),
        lambda x: (EQ21_NONE, *mirror_pylons(x), NO_INERTIA, NO_INERTIA),
    ),
    _family(
        "point stores, mirror pylons, bare airframe free",
        (PYLON, BARE),
        lambda x: (body(*x[3:7]), *mirror_pylons(x), NO_INERTIA, NO_INERTIA),
    ),
    _family(
        "slender stores, mirror pylons, bare airframe = Eq. 21 none",
        (PYLON, SLENDER),
        lambda x: (EQ21_NONE, *mirror_pylons(x), slender(*x[3:5]), slender(*x[3:5])),
    ),
    _family(
        "slender stores, mirror pylons, bare airframe free (the defaults)",
        (PYLON, SLENDER, BARE),
        lambda x: (body(*x[5:9]), *mirror_pylons(x), slender(*x[3:5]), slender(*x[3:5])),
    ),
    _family(
        "stores of any shape (tilted in xz), mirror pylons, bare free",
        (PYLON, STORE_BODY, BARE),
        lambda x: (body(*x[7:11]), *mirror_pylons(x), body(*x[3:7]), mirrored(body(*x[3:7]))),
    ),
    _family(
        "slender stores, two independent pylons, bare free",
        (PYLON, RIGHT_PYLON, SLENDER, BARE),
        lambda x: (
            body(*x[8:12]),
            (x[0], x[1], x[2]),
            (x[3], x[4], x[5]),
            slender(*x[6:8]),
            slender(*x[6:8]),
        ),
    ),
    _family(
        "as the defaults, off-diagonals read as products of inertia",
        (PYLON, SLENDER, BARE),
        lambda x: (body(*x[5:9]), *mirror_pylons(x), slender(*x[3:5]), slender(*x[3:5])),
        products_of_inertia=True,
    ),
)


def tensors(layout: Layout) -> np.ndarray:
    """The 18 entries of the three tabulated phases by the parallel-axis theorem about each phase's CoM."""
    bare, left, right, own_left, own_right = layout
    values = []
    for left_on, right_on in PHASES.values():
        parts = [(M_BARE, (0.0, 0.0, 0.0), bare)]
        if left_on:
            parts.append((M_STORE, tuple(left), own_left))
        if right_on:
            parts.append((M_STORE, tuple(right), own_right))
        values.extend(parallel_axis_inertia(parts, centre_of_mass(parts)))
    return np.array(values)


def target(family: Family) -> np.ndarray:
    sign = np.array([1, 1, 1, -1, -1, -1] if family.products_of_inertia else [1] * 6, dtype=float)
    return np.concatenate([np.array(TABLE[name]) * sign for name in PHASES])


@dataclass(frozen=True)
class Fit:
    family: Family
    parameters: np.ndarray
    residuals: np.ndarray  # computed - table, kg m^2, phase by phase in ENTRIES order

    @property
    def rms(self) -> float:
        return float(np.sqrt(np.mean(self.residuals**2)))

    @property
    def worst(self) -> tuple[float, str]:
        k = int(np.argmax(np.abs(self.residuals)))
        return float(self.residuals[k]), f"{list(PHASES)[k // 6]} {ENTRIES[k % 6]}"


def best_fit(family: Family, starts: int = STARTS) -> Fit:
    """The least-squares optimum over the family, best of `starts` seeded starts inside the bounds."""
    lower, upper = np.array(family.lower), np.array(family.upper)
    goal = target(family)
    generator = np.random.default_rng(0)
    best = None
    for _ in range(starts):
        start = lower + (upper - lower) * generator.uniform(0.05, 0.95, len(lower))
        fit = least_squares(
            lambda x: tensors(family.layout(x)) - goal,
            start,
            bounds=(lower, upper),
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
        )
        if best is None or fit.cost < best.cost:
            best = fit
    return Fit(family, best.x, best.fun)


def _position(r) -> str:
    return f"({r[0]:+.2f}, {r[1]:+.2f}, {r[2]:+.2f})"


def markdown_rows(fits: list[Fit]) -> list[str]:
    rows = []
    for fit in fits:
        value, where = fit.worst
        _, left, right, _, _ = fit.family.layout(fit.parameters)
        rows.append(
            f"| {fit.family.name} | {len(fit.parameters)} | {fit.rms:.3f} | {value:+.3f} ({where}) | "
            f"{_position(left)} | {_position(right)} |"
        )
    return rows


@pytest.mark.slow
def test_no_geometry_reproduces_eq21_and_docs_stores_shows_the_fits() -> None:
    """Every family misses Eq. 21 by at least 1000 times its printing precision (the best, with the
    most freedom, by 0.05 kg m^2); more freedom never fits worse (a check that the optimiser found
    each optimum); docs/stores.md carries exactly these rows."""
    fits = [best_fit(family) for family in FAMILIES]
    for fit in fits:
        assert np.abs(fit.residuals).max() > 1000 * PRINTED_PRECISION, fit.family.name
    rms = {fit.family.name: fit.rms for fit in fits}
    names = [family.name for family in FAMILIES]
    for narrower, wider in ((0, 1), (0, 2), (1, 3), (2, 3), (3, 4), (3, 5)):
        assert rms[names[wider]] <= rms[names[narrower]] * (1 + 1e-6), (names[narrower], names[wider])
    page = STORES_MD.read_text(encoding="utf-8")
    for row in markdown_rows(fits):
        assert row in page, row


def test_the_fit_machinery_recovers_a_geometry_exactly() -> None:
    """Against tensors made from a known geometry instead of Eq. 21, the same fit finds a zero residual:
    the misses above are Eq. 21's, not the optimiser's."""
    family = FAMILIES[3]
    truth = np.array([-0.1, 0.8, -0.05, 0.2, 0.15, 1.2, 8.4, 0.01, -0.5])
    made = tensors(family.layout(truth))
    lower, upper = np.array(family.lower), np.array(family.upper)
    fit = least_squares(
        lambda x: tensors(family.layout(x)) - made,
        (lower + upper) / 2,
        bounds=(lower, upper),
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
    )
    assert np.abs(fit.fun).max() < 1e-9


if __name__ == "__main__":
    print(
        "| geometry family | free parameters | RMS miss [kg·m²] | largest miss [kg·m²] "
        "| left store at [m] | right store at [m] |"
    )
    print("|---|---|---|---|---|---|")
    print("\n".join(markdown_rows([best_fit(family) for family in FAMILIES])))
