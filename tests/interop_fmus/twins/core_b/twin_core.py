"""Helper bundled in CoreUserB.fmu; its namesake in the other FMU holds another SCALE."""

SCALE = 2.0
