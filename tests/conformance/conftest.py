"""The toy FMUs' fixture for every conformance test."""

from fmus.fixtures import toy_fmu_dir  # noqa: F401 - the fixture, for every test here
