"""Tests of our FMUs as built (vtol_fmi, vtol_fmi3, vtol_fmus), through fmpy."""
