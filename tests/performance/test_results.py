"""Speed never changes results: a short flight matches, bit for bit, the reference made before tuning.

`tests/data/performance_reference.npz` holds every recorded output of a 3 s flight of the five
FMUs (built from the sources) with Jacobi and with Gauss-Seidel, made by this file's `__main__`
from the code as it was before any of the speed work of issue 9. The flight starts on the ground
(lift-off, ground contact), flies in turbulence (W20 = 7.72 m/s, seed 1) and releases the right
store at 1.005 s, off the 10 ms grid (a split step), and the left one at 2.5 s: every FMU, both
release phases, event alignment and the affine routes all take part.

Tolerance: none. Every optimisation keeps the floating-point operations and their order, so the
doubles must be identical; a difference of one ulp means the arithmetic changed. (The reference
is tied to this platform's libm and numpy's PCG64 normals; regenerate it, with the reason, only
for a deliberate change of the physics: `python tests/performance/test_results.py`. Regenerated
once so far: issue 26's step-independent wind, which changed the gust realisation.)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.build import fmus as build
from vtol_cosim.plan.checks import Override

REFERENCE = Path(__file__).parents[1] / "data" / "performance_reference.npz"
FIVE = ("Trajectory", "PayloadRelease", "Controller", "Wind", "Plant")
STOP = 3.0
OVERRIDES = (
    Override("PayloadRelease", "t_release_right", 1.005),
    Override("PayloadRelease", "t_release_left", 2.5),
)
ALGORITHMS = ("jacobi", "gauss-seidel")


def fly(archive: Path, algorithm: str, out_dir: Path | None = None):
    spec = ScenarioSpec(
        archive,
        out_dir=out_dir,
        stop_time=STOP,
        algorithm=algorithm,
        overrides=OVERRIDES,
        outputs=Outputs(csv=True, mat=False, summary=False, plots=False),
    )
    return run_scenario(spec).result


def _key(algorithm: str) -> str:
    return algorithm.replace("-", "_")


@pytest.fixture(scope="module")
def archive(scenario_archive) -> Path:
    return scenario_archive("staggered")


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(REFERENCE) as data:
        return {k: data[k] for k in data.files}


def _differences(expected: np.ndarray, got: np.ndarray, columns: tuple[str, ...]) -> str:
    bad = np.flatnonzero((expected != got).any(axis=0))
    worst = [(columns[k], float(np.max(np.abs(expected[:, k] - got[:, k])))) for k in bad[:5]]
    return ", ".join(f"{name} by up to {diff:.3g}" for name, diff in worst)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_short_flight_is_bit_identical_to_the_reference(archive, reference, algorithm, tmp_path):
    result = fly(archive, algorithm, tmp_path)
    key = _key(algorithm)
    assert result.columns == tuple(reference["columns"].tolist())
    assert np.array_equal(result.time, reference[f"{key}_time"])
    expected = reference[f"{key}_values"]
    assert expected.shape == result.values.shape
    assert np.array_equal(result.values, expected), _differences(expected, result.values, result.columns)
    # the streamed CSV holds the same doubles (shortest round-trip decimals)
    header, *rows = (tmp_path / "results.csv").read_text().splitlines()
    assert header.split(",") == ["time", *result.columns]
    csv = np.array([[float(v) for v in row.split(",")] for row in rows])
    assert np.array_equal(csv[:, 0], result.time) and np.array_equal(csv[:, 1:], expected)


def test_the_reference_is_a_flight_that_exercises_every_component(reference):
    """Guards the reference itself: lift-off, turbulence, both releases on their (off-grid) times."""
    columns = tuple(reference["columns"].tolist())
    for algorithm in ALGORITHMS:
        key = _key(algorithm)
        time, values = reference[f"{key}_time"], reference[f"{key}_values"]
        column = {
            name: values[:, columns.index(name)] for name in ("Plant.z", "PayloadRelease.mass", "Wind.wind_x")
        }
        assert 1.005 in time.tolist() and 2.5 in time.tolist() and time[-1] == STOP
        assert column["Plant.z"][0] == 0.0 and column["Plant.z"][-1] > 0.05  # off the ground
        assert np.ptp(column["Wind.wind_x"]) > 0.1  # turbulence on
        masses = sorted(set(column["PayloadRelease.mass"].tolist()))
        assert masses == pytest.approx([32.47, 36.47, 40.47], abs=1e-12)


def write_reference() -> None:
    """Fly both algorithms on FMUs freshly built from the sources and store the results."""
    with tempfile.TemporaryDirectory(prefix="vtol_reference_") as tmp:
        fmu_dir = Path(tmp)
        build.build_all(dest_dir=fmu_dir, names=list(FIVE))
        archive = build.pack_scenario("staggered", fmu_dir=fmu_dir, ssp_dir=fmu_dir)
        data: dict[str, np.ndarray] = {}
        for algorithm in ALGORITHMS:
            result = fly(archive, algorithm)
            data[f"{_key(algorithm)}_time"] = result.time
            data[f"{_key(algorithm)}_values"] = result.values
            data["columns"] = np.array(result.columns)
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **data)
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size} bytes)", file=sys.stderr)


if __name__ == "__main__":
    write_reference()
