"""Deliberately broken FMUs, one per role: our wrapper with one thing wrong, built with pythonfmu.

Each `broken_<role>.py` script beside this module defines the role's class with one fault; the
kit must fail the test that names that fault (tests/kit/test_kit.py).
"""

from __future__ import annotations

from pathlib import Path

from pythonfmu.builder import FmuBuilder
from vtol_cosim.build.fmus import BUNDLED_PACKAGES, WRAPPER_DIR

HERE = Path(__file__).resolve().parent


def build_broken(role: str, dest_dir: Path) -> Path:
    """`dest_dir/<role>.fmu` from broken_<script>.py (with our wrappers bundled beside it)."""
    return build_script(HERE / f"broken_{role}.py", dest_dir)


def build_script(script: Path, dest_dir: Path) -> Path:
    """`dest_dir/<script's stem>.fmu`: the pythonfmu slave `script` defines, our wrappers bundled."""
    return Path(
        FmuBuilder.build_FMU(
            script,
            dest=dest_dir / f"{script.stem}.fmu",
            project_files=[*BUNDLED_PACKAGES, WRAPPER_DIR],
        )
    )
