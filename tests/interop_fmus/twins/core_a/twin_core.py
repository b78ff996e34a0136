"""Helper bundled in CoreUserA.fmu; its namesake in the other FMU holds another SCALE."""

SCALE = 1.0
