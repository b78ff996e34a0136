"""argparse types for numbers on the command line, written as XML Schema and C write them.

Python's float() and int() also take `1_5` and digits of other scripts (`١٥`) as 15: a value
that would be refused in an .ssv file must be refused on the command line too.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable


def ascii_number(kind: Callable[[str], float | int], text: str) -> float | int:
    """`kind(text)` for a number in ASCII digits without `_`, else ValueError (saying so)."""
    if not text.isascii() or "_" in text:
        raise ValueError(f"{text!r} (ASCII digits only, no '_')")
    return kind(text)


def _ascii_number(kind: Callable[[str], float | int], name: str) -> Callable[[str], float | int]:
    def parse(text: str) -> float | int:
        try:
            return ascii_number(kind, text)
        except ValueError as error:
            shown = str(error) if "ASCII" in str(error) else repr(text[:200])
            raise argparse.ArgumentTypeError(f"invalid {name} value: {shown}") from None

    parse.__name__ = name
    return parse


ascii_float = _ascii_number(float, "float")
ascii_int = _ascii_number(int, "int")
