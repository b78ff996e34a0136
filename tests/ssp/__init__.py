"""Tests of reading, validating and writing SSP (vtol_cosim.ssp)."""
