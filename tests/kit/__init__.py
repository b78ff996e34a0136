"""Tests of the test kit (vtol_cosim.kit)."""
