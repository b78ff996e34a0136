"""The slave of a component by the FMU interface it runs through: co-simulation (`Slave`) or model
exchange (`ModelExchangeSlave`, imported only when a component needs it). Apart from slave.py so
that neither slave module imports the other's subclass."""

from __future__ import annotations

from vtol_cosim.master.routing import ReadWhole, SignalBuffers
from vtol_cosim.master.slave import Slave
from vtol_cosim.plan.resolve import ComponentPlan
from vtol_cosim.ssp.archive import UnpackedFmus


def make_slave(
    plan: ComponentPlan, k: int, buffers: SignalBuffers, read_all: ReadWhole, folders: UnpackedFmus
) -> Slave:
    """The slave of component `plan`: a `Slave`, or for model exchange a `ModelExchangeSlave`;
    its FMU unpacked in `folders` (the session's)."""
    if plan.interface == "ModelExchange":
        from vtol_cosim.master.model_exchange import ModelExchangeSlave

        return ModelExchangeSlave(plan, k, buffers, read_all, folders)
    return Slave(plan, k, buffers, read_all, folders)
