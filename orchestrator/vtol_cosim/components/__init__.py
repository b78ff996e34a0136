"""Bring your own component: the five components' contracts, and swapping an FMU for another."""
