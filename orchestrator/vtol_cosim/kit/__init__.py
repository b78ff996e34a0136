"""The per-FMU test kit (`vtol-cosim check-fmu FILE --as ROLE`): one module of checks per role."""
