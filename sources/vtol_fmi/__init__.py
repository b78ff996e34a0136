"""Shared plumbing for the vtol-cosim FMUs (bundled, identical, in every FMU).

`FmuModel` and `CoreModel` hold an FMU's behaviour whatever its FMI version; `VtolSlave` makes it an
FMI 2.0 FMU (pythonfmu); `vtol_fmi3.Vtol3Slave` makes it an FMI 3.0 one (pythonfmu3).
"""

from .core_slave import CoreModel
from .model import VERSION, FmuModel
from .slave import VtolSlave
from .variables import POSITIVE, Var, real

__all__ = ["POSITIVE", "VERSION", "CoreModel", "FmuModel", "Var", "VtolSlave", "real"]
