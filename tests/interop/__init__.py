"""Tests of our FMUs and SSPs in other tools (vtol_cosim.interop, fmpy, libcosim, C hosts)."""
