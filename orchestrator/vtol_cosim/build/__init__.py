"""Building the project's FMUs (FMI 2.0 and 3.0) and packing the scenario archives."""
