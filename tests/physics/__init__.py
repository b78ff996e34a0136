"""Tests of the physics cores (vtol_physics) against theory and independent references."""
