"""Shared helpers of the interoperability tests (import them into a test module to use them)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from .toys import TOYS, build_in_subprocess

CHAIN_TOYS = ("InteropOscillator", "InteropGain", "InteropIntegrator")


@pytest.fixture(scope="session")
def toys(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Model identifier -> toy FMU, built once per session in a fresh interpreter.

    Several test modules import this fixture; they share one build folder under pytest's base temp.
    """
    folder = tmp_path_factory.getbasetemp() / "interop_toys"
    if not all((folder / f"{name}.fmu").is_file() for name in TOYS):
        build_in_subprocess(folder)
    return {name: folder / f"{name}.fmu" for name in TOYS}


def run_python(code: str, timeout: float = 60.0, **kwargs) -> subprocess.CompletedProcess:
    """Run `code` in a fresh interpreter of this venv (its own module cache and embedded FMUs)."""
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, check=False, **kwargs
    )
