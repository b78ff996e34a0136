"""What is VTOL-specific: the flight summary, the plots, the paper's figures, the reference."""
