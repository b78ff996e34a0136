"""Build the toy FMUs of this folder with pythonfmu, as the tests' fixtures need them."""

from __future__ import annotations

from pathlib import Path

from pythonfmu.builder import FmuBuilder
from vtol_cosim.build.fmus import BUNDLED_PACKAGES

HERE = Path(__file__).resolve().parent
TOYS = {
    "Integrator": ("toy_integrator.py",),
    "Gain": ("toy_gain.py",),
    "Step": ("toy_step.py",),
    "Adder": ("toy_adder.py",),
    "KilometreIntegrator": ("toy_kilometre_integrator.py", "toy_integrator.py"),
}


def build_toy(name: str, dest_dir: Path) -> Path:
    """Build toy `name` (a key of TOYS) into `dest_dir/<name>.fmu` and return its path."""
    script, *extra = TOYS[name]
    return Path(
        FmuBuilder.build_FMU(
            HERE / script,
            dest=dest_dir / f"{name}.fmu",
            project_files=[*BUNDLED_PACKAGES, *(HERE / e for e in extra)],
        )
    )
