"""Tests of the campaigns (vtol_cosim.campaign)."""
