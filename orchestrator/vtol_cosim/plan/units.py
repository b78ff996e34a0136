"""Unit conversion as affine maps, composed once per connection before the run.

A value v in unit U is U.factor * v + U.offset in SI; converting from A to B is therefore the
affine map v -> (A.factor * v + A.offset - B.offset) / B.factor, defined when A and B have the
same SI exponents.
"""

from __future__ import annotations

from dataclasses import dataclass

from vtol_cosim.ssp.reader import BASE_UNITS, Unit


@dataclass(frozen=True)
class Affine:
    """v -> factor * v + offset."""

    factor: float = 1.0
    offset: float = 0.0

    def then(self, other: Affine) -> Affine:
        """This map followed by `other`."""
        return Affine(other.factor * self.factor, other.factor * self.offset + other.offset)

    def __call__(self, value: float) -> float:
        return self.factor * value + self.offset


IDENTITY = Affine()


class UnitMismatch(ValueError):
    """Two units of different dimensions, or a unit name without a definition."""


def conversion(source: Unit | None, target: Unit | None) -> Affine:
    """The map from values in `source` to values in `target` (identity when either is unknown)."""
    if source is None or target is None:
        return IDENTITY
    if not source.same_dimension(target):
        raise UnitMismatch(
            f"unit '{source.name}' ({dimension(source)}) cannot convert to "
            f"'{target.name}' ({dimension(target)})"
        )
    return Affine(source.factor / target.factor, (source.offset - target.offset) / target.factor)


def dimension(unit: Unit) -> str:
    """`m.s-1` style text of a unit's SI exponents, for messages."""
    text = ".".join(b if e == 1 else f"{b}{e}" for b, e in zip(BASE_UNITS, unit.exponents) if e)
    return text or "1"
