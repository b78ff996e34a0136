"""Tests of the co-simulation master (vtol_cosim.master)."""
