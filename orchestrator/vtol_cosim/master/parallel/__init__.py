"""The two-process Jacobi, private to the master: worker process, shared block, spin waits."""
