"""Tests of the public API (vtol_cosim.api)."""
