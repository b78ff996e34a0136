"""Shared pythonfmu plumbing for the vtol-cosim FMUs (bundled, identical, in every FMU)."""
from .core_slave import CoreSlave
from .slave import VERSION, VtolSlave
from .variables import Var, real

__all__ = ["VERSION", "CoreSlave", "Var", "VtolSlave", "real"]
