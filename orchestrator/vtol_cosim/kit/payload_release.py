"""PayloadRelease's kit: mass, inertia and CoM in each release phase (Table 1, Eq. 21).

Table 1: 32.47 kg airframe and two 4 kg stores; Eq. 21 as printed: both stores attached, the
left one alone (the right released first, as in the staggered flight) and none. The right store
alone mirrors the left one (Ixy and Iyz change sign, the contract's statement). A store is gone
from the first communication point at or after its release time; the CoM offset is 0 in the
paper's model.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from vtol_cosim.kit.harness import Candidate, Member, fly
from vtol_cosim.kit.report import Check

ENTRIES = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
BOTH = (12.5298, 1.6518, 14.0937, 0.0, 0.0855, 0.0)
LEFT_ONLY = (10.4760, 1.4343, 11.8535, 0.3404, 0.0572, 0.1771)
RIGHT_ONLY = (10.4760, 1.4343, 11.8535, -0.3404, 0.0572, -0.1771)
NONE = (8.3268, 1.2168, 9.5178, 0.0, 0.0288, 0.0)
CASES = (  # name, t_release_right, t_release_left
    ("staggered (right at 100 s, left at 200 s)", 100.0, 200.0),
    ("simultaneous (both at 200 s)", 200.0, 200.0),
    ("left first (left at 100 s, right at 200 s)", 200.0, 100.0),
)


def expected(t: np.ndarray, right: float, left: float) -> tuple[np.ndarray, np.ndarray]:
    """Mass [kg] and the six entries of Eq. 21 at times t."""
    left_on, right_on = t < left, t < right
    mass = 32.47 + 4.0 * left_on + 4.0 * right_on
    phases = np.where(
        (left_on & right_on)[:, None],
        BOTH,
        np.where(
            (left_on & ~right_on)[:, None],
            LEFT_ONLY,
            np.where((~left_on & right_on)[:, None], RIGHT_ONLY, NONE),
        ),
    )
    return mass, phases


def _phases(case: tuple[str, float, float]) -> Callable[[Candidate, dict[str, Path]], list[Check]]:
    """The bench of one release sequence."""
    name, right, left = case

    def bench(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
        """Mass, tensor and CoM at every point of 250 s, 1 s apart, the release times among them."""
        member = Member(
            "PayloadRelease",
            candidate.replacement.fmu,
            {"t_release_right": right, "t_release_left": left},
            events=("t_release_right", "t_release_left"),
        )
        flown = fly([member], [], 250.0, 1.0, candidate)
        mass, tensor = expected(flown.time, right, left)
        measured = np.stack([flown[f"PayloadRelease.{e}"] for e in ENTRIES], -1)
        com = np.stack([flown[f"PayloadRelease.com_{a}"] for a in "xyz"], -1)
        return [
            Check(
                f"{name}: mass",
                float(np.max(np.abs(flown["PayloadRelease.mass"] - mass))),
                1e-9,
                "kg",
                "40.47 -> 36.47 -> 32.47 kg (Table 1)",
            ),
            Check(
                f"{name}: inertia entries",
                float(np.max(np.abs(measured - tensor))),
                1e-9,
                "kg.m2",
                "Eq. 21 as printed",
            ),
            Check(f"{name}: CoM offset", float(np.max(np.abs(com))), 1e-9, "m", "0 in the paper's model"),
        ]

    bench.__name__ = name
    return bench


BENCHES = tuple(_phases(case) for case in CASES)
