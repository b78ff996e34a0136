"""vtol-cosim: the fmpy-based SSP master, the FMU build and the `vtol-cosim` command."""

__version__ = "0.1.0"
