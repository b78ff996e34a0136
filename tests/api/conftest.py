"""Fixtures of the public API's tests: a small system of C FMUs (no pythonfmu), beside the VTOL flights."""

from __future__ import annotations

from pathlib import Path

import pytest
from corpus.toys import HAVE_GCC
from interop.test_fmi_versions import fmus, system  # noqa: F401 (fixture)


@pytest.fixture(scope="module")
def ring(tmp_path_factory: pytest.TempPathFactory, request: pytest.FixtureRequest) -> Path:
    """The CToy ring of tests/interop/test_fmi_versions.py: C FMUs of FMI 1.0, 2.0, 3.0; stop 1 s, no step
    (the default 10 ms)."""
    if not HAVE_GCC:
        pytest.skip("CToy is compiled with gcc")
    return system(tmp_path_factory.mktemp("ring"), request.getfixturevalue("fmus"))
