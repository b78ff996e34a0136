"""How messages count things: `counted(1, "seed")` is "1 seed", `counted(3, "seed")` "3 seeds"."""

from __future__ import annotations


def counted(number: int, noun: str, plural: str | None = None) -> str:
    """`number` and `noun`, in the plural (`plural`, else noun + "s") unless the number is 1."""
    return f"{number} {noun if number == 1 else plural or noun + 's'}"
