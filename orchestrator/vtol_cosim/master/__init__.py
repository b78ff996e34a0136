"""Running a plan: the execution, the coupling algorithms, the FMU slaves, the routing."""
