"""Tests of the command line (vtol_cosim.cli*, vtol_cosim.wording)."""
