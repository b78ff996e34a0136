"""Tests of the builds (vtol_cosim.build, vtol_cosim.paths) and the wheel."""
