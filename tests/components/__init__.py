"""Tests of the component contracts and swaps (vtol_cosim.components)."""
