"""Tests of the README and docs/: what they name exists, their recipes run."""
