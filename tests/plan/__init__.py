"""Tests of the plan of a run (vtol_cosim.plan)."""
