"""Build CController (ccontroller.c), the cascaded PID in C, as an FMI 2.0 co-simulation FMU with gcc.

Its variables are the Controller's contract (docs/components.md), in the order of the value
references ccontroller.c uses; the modelDescription is written here, as another tool would.
"""

from __future__ import annotations

from pathlib import Path

from corpus.toys import build_c_fmu

HERE = Path(__file__).resolve().parent

INPUTS = (
    ("x", "m"), ("y", "m"), ("z", "m"), ("vx", "m/s"), ("vy", "m/s"), ("vz", "m/s"),
    ("phi", "rad"), ("theta", "rad"), ("psi", "rad"), ("p", "rad/s"), ("q", "rad/s"), ("r", "rad/s"),
    ("x_ref", "m"), ("y_ref", "m"), ("z_ref", "m"), ("psi_ref", "rad"),
    ("vx_ref", "m/s"), ("vy_ref", "m/s"), ("vz_ref", "m/s"), ("r_ref", "rad/s"),
    ("com_x", "m"), ("com_y", "m"),
)  # fmt: skip
PARAMETERS = (
    ("Kp_t", "N/m", 25.0), ("Ki_t", "N/(m.s)", 8.0), ("Kd_t", "N.s/m", 110.0),
    ("Kp_r", "1/s2", 2.0), ("Ki_r", "1/s3", 0.1), ("Kd_r", "1/s", 5.0),
    ("mass_nominal", "kg", 40.47), ("Ixx_nominal", "kg.m2", 12.5298), ("Iyy_nominal", "kg.m2", 1.6518),
    ("Izz_nominal", "kg.m2", 14.0937), ("g", "m/s2", 9.80665), ("k_lift", "N.s2/rad2", 1.2),
    ("k_drag", "N.m.s2/rad2", 0.083), ("arm_length", "m", 0.5), ("omega_min", "rad/s", 0.0),
    ("omega_max", "rad/s", 13.0), ("tilt_max", "rad", 0.52359877559829882),
)  # fmt: skip
OUTPUTS = (
    ("omega1", "rad/s"), ("omega2", "rad/s"), ("omega3", "rad/s"), ("omega4", "rad/s"), ("thrust", "N"),
    ("torque_x", "N.m"), ("torque_y", "N.m"), ("torque_z", "N.m"), ("phi_setpoint", "rad"),
    ("theta_setpoint", "rad"),
)  # fmt: skip
UNITS = {  # name: SI exponents
    "m": 'm="1"', "m/s": 'm="1" s="-1"', "m/s2": 'm="1" s="-2"', "rad": 'rad="1"', "rad/s": 'rad="1" s="-1"',
    "kg": 'kg="1"', "kg.m2": 'kg="1" m="2"', "N": 'kg="1" m="1" s="-2"', "N.m": 'kg="1" m="2" s="-2"',
    "N/m": 'kg="1" s="-2"', "N/(m.s)": 'kg="1" s="-3"', "N.s/m": 'kg="1" s="-1"', "1/s": 's="-1"',
    "1/s2": 's="-2"', "1/s3": 's="-3"', "N.s2/rad2": 'kg="1" m="1" rad="-2"',
    "N.m.s2/rad2": 'kg="1" m="2" rad="-2"',
}  # fmt: skip


DEGREES = ("phi", "theta", "psi", "psi_ref", "phi_setpoint", "theta_setpoint")  # with degrees=True
DEG = '<Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>'


def _variables(version: int, degrees: bool = False) -> str:
    """The ScalarVariables, value references as ccontroller.c numbers them (FMI 1.0: parameters
    are variability="parameter", no initial)."""
    parameter = 'variability="parameter"' if version == 1 else 'causality="parameter" variability="fixed"'
    calculated = "" if version == 1 else ' initial="calculated"'

    def unit_of(name: str, unit: str) -> str:
        return "deg" if degrees and name in DEGREES else unit

    rows = [
        f'<ScalarVariable name="{name}" valueReference="{vr}" causality="input" variability="continuous">'
        f'<Real unit="{unit_of(name, unit)}" start="0"/></ScalarVariable>'
        for vr, (name, unit) in enumerate(INPUTS)
    ]
    rows += [
        f'<ScalarVariable name="{name}" valueReference="{len(INPUTS) + k}" {parameter}>'
        f'<Real unit="{unit}" start="{start!r}"/></ScalarVariable>'
        for k, (name, unit, start) in enumerate(PARAMETERS)
    ]
    first_output = len(INPUTS) + len(PARAMETERS)
    rows += [
        f'<ScalarVariable name="{name}" valueReference="{first_output + k}" causality="output" '
        f'variability="continuous"{calculated}><Real unit="{unit_of(name, unit)}"/></ScalarVariable>'
        for k, (name, unit) in enumerate(OUTPUTS)
    ]
    rows.append(
        f'<ScalarVariable name="com_feedforward" valueReference="0" {parameter}><Boolean start="false"/>'
        "</ScalarVariable>"
    )
    return "".join(rows)


def _description(version: int, degrees: bool = False) -> str:
    if version == 1:
        return (
            '<?xml version="1.0" encoding="UTF-8"?>\n'
            '<fmiModelDescription fmiVersion="1.0" modelName="CController1" modelIdentifier="CController1" '
            'guid="{5c0d9a1e-cfa0-4000-8000-000000000031}" generationTool="gcc (vtol-cosim tests)" '
            'numberOfContinuousStates="0" numberOfEventIndicators="0">'
            f"<ModelVariables>{_variables(1)}</ModelVariables>"
            "<Implementation><CoSimulation_StandAlone><Capabilities "
            'canHandleVariableCommunicationStepSize="true"/></CoSimulation_StandAlone></Implementation>'
            "</fmiModelDescription>\n"
        )
    first_output = len(INPUTS) + len(PARAMETERS)
    indices = range(first_output + 1, first_output + len(OUTPUTS) + 1)
    outputs = "".join(f'<Unknown index="{i}" dependencies=""/>' for i in indices)
    initial = "".join(f'<Unknown index="{i}"/>' for i in indices)
    units = "".join(f'<Unit name="{n}"><BaseUnit {e}/></Unit>' for n, e in UNITS.items()) + DEG * degrees
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiModelDescription fmiVersion="2.0" modelName="CController" '
        'guid="{5c0d9a1e-cfa0-4000-8000-000000000030}" generationTool="gcc (vtol-cosim tests)" '
        'description="The cascaded PID of Fig. 4 (Eqs. 22-23) in C" variableNamingConvention="flat">'
        '<CoSimulation modelIdentifier="CController" canHandleVariableCommunicationStepSize="true"/>'
        f"<UnitDefinitions>{units}</UnitDefinitions><ModelVariables>{_variables(2, degrees)}</ModelVariables>"
        f"<ModelStructure><Outputs>{outputs}</Outputs><InitialUnknowns>{initial}</InitialUnknowns>"
        "</ModelStructure></fmiModelDescription>\n"
    )


def build_ccontroller(
    dest_dir: Path, version: int = 2, degrees: bool = False, anti_windup: bool = True, exits: bool = False
) -> Path:
    """`dest_dir/CController.fmu` (FMI 2.0) or `CController1.fmu` (FMI 1.0): ccontroller.c by gcc;
    `degrees` (FMI 2.0): its attitude angles in degrees, in `CControllerDeg/CController.fmu`;
    without `anti_windup` (broken on purpose), in `CControllerWindup/CController.fmu`; `exits`
    (FMI 2.0, hostile): `_exit(0)` in fmi2DoStep from t = 1 s, in `CControllerExit/CController.fmu`."""
    name = "CController" if version == 2 else "CController1"
    folder = dest_dir / "CControllerDeg" if degrees else dest_dir
    folder = folder if anti_windup else folder / "CControllerWindup"
    folder = folder / "CControllerExit" if exits else folder
    folder.mkdir(parents=True, exist_ok=True)
    flags = (f"-DFMI_VERSION={version}", "-fvisibility=hidden", *(("-DDEGREES",) if degrees else ()))
    flags += () if anti_windup else ("-DNO_ANTI_WINDUP",)
    flags += ("-DEXIT_IN_STEP",) if exits else ()
    return build_c_fmu(
        HERE / "ccontroller.c", _description(version, degrees), folder / f"{name}.fmu", flags=flags
    )
