"""A Trajectory twin under other names and units, as a user's own FMU would be (built with pythonfmu).

Our mission reference, but its height is `height` in centimetres and its heading `heading` in
degrees, with an extra output (`speed_ref`, m/s) and an extra, unconnected input (`trim`): the
swap must fly it through `--replace-map z_ref=height psi_ref=heading`, converting the units as
SSP does, and record its outputs under the contract's names and units.
"""

import math
from xml.etree.ElementTree import SubElement

from vtol_fmi import Var, real
from vtol_fmus import vtol_trajectory

RENAMED = {"z_ref": ("height", "cm", 0.01), "psi_ref": ("heading", "deg", math.pi / 180)}


def _twin(var: Var) -> Var:
    name, _, _ = RENAMED.get(var.name, (var.name, None, None))
    return Var(name, var.causality, var.unit, var.description, var.start, var.min, var.max, var.tunable)


class TwinTrajectory(vtol_trajectory.Trajectory):
    VARIABLES = (
        *(_twin(v) for v in vtol_trajectory.Trajectory.VARIABLES),
        real("speed_ref", "output", "m/s", "Reference speed, horizontal"),
        real("trim", "input", "m", "Unused"),
    )

    def _publish(self, ref) -> None:
        super()._publish(ref)
        self.height = ref.z_ref / RENAMED["z_ref"][2]
        self.heading = ref.psi_ref / RENAMED["psi_ref"][2]
        self.speed_ref = math.hypot(ref.vx_ref, ref.vy_ref)

    def to_xml(self, model_options: dict[str, str] = {}):  # noqa: B006 (pythonfmu's signature)
        root = super().to_xml(model_options)
        definitions = root.find("UnitDefinitions")
        for name, unit, factor in RENAMED.values():
            base = "m" if unit == "cm" else "rad"
            definition = SubElement(definitions, "Unit", name=unit)
            SubElement(definition, "BaseUnit", {base: "1", "factor": repr(factor)})
            next(v for v in root.iter("ScalarVariable") if v.get("name") == name)[0].set("unit", unit)
        return root
