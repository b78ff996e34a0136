"""Tests of the recorders and result files (vtol_cosim.outputs)."""
