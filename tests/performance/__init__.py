"""Tests of the fast paths' exact results, the benchmarks' scripts, vtol_cosim.cpu_load."""
