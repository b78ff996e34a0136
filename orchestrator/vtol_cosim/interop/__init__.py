"""Helpers that run our FMUs and SSPs in other tools (libcosim), for comparisons and benchmarks."""

from vtol_cosim.interop.libcosim import LibcosimError, run_with_libcosim

__all__ = ["LibcosimError", "run_with_libcosim"]
