"""FMI 3.0 plumbing for the vtol-cosim FMUs (bundled in the FMI 3.0 FMUs only, so that the FMI 2.0
ones need no pythonfmu3): `Vtol3Slave` renders an `FmuModel` of `vtol_fmi` as FMI 3.0."""

from .slave import Vtol3Slave

__all__ = ["Vtol3Slave"]
