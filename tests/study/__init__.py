"""Tests of the study: its flights, figures and plots (vtol_cosim.study)."""
