"""Tests of bad input and failures (vtol_cosim.errors): one line, exit 2, nothing lost."""
