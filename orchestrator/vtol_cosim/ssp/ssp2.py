"""What SSP 2.0 adds to the files the reader reads: FMI 3.0 types, arrays, binary and clock types.

SSP 2.0 keeps SSP 1.0's namespaces and elements and adds, in connectors (`ssc:` type choice) and
parameter values (`ssv:`), the FMI 3.0 types: Float64 and Float32 (read as the master's Real),
Int8 ... UInt64 (Integer), besides Real, Integer, Boolean, String and Enumeration; a connector may be
an array (`ssc:Dimension` children, each with a fixed `size`, a `sizeConnector` or neither: then
the FMU's variable gives it), and a parameter value may hold an array's values (a list in `value`,
row-major as FMI serialises arrays; String and Enumeration values as `ssv:Value` children). The
elements of an array are expanded against the FMU in plan/arrays.py. `ssc:Binary` and `ssc:Clock`
connectors, `ssv:Binary` values and clocks (`ssd:Clock`) are refused, naming the construct. The
reader calls this module only for what its SSP 1.0 code does not read (scalar Real, Integer,
Boolean, String and Enumeration connectors and values, and connectors without a type, are its
own), so what it read before reads exactly as before.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from lxml import etree

from vtol_cosim.errors import ConfigurationError

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
INTEGERS = tuple(f"{sign}Int{bits}" for bits in (8, 16, 32, 64) for sign in ("", "U"))
SIGNAL_TYPE = {  # an SSP 2.0 type element -> the master's signal type
    "Real": "Real",
    "Float64": "Real",
    "Float32": "Real",
    "Integer": "Integer",
    **{name: "Integer" for name in INTEGERS},
    "Enumeration": "Enumeration",
    "Boolean": "Boolean",
    "String": "String",
}
REFUSED = {
    "Binary": "binary data is not supported (FMI 3.0 Binary variables are not connected or bound)",
    "Clock": "clocks are not supported (FMI 3.0 clocked partitions are not run)",
}
_DOUBLE = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
Value = float | int | bool | str


def _label(element: etree._Element) -> str:
    qname = etree.QName(element)
    prefix = {SSC: "ssc", SSV: "ssv"}.get(qname.namespace or "", "ssd")
    name = element.get("name")
    return f"{prefix}:{qname.localname}{f' {name!r}' if name else ''} (line {element.sourceline})"


def _typed(element: etree._Element, namespace: str) -> etree._Element | None:
    """The element's type child (`ssc:Float64`, `ssv:Int32`, ...), if it has one."""
    kinds = (*SIGNAL_TYPE, *REFUSED)
    return next(
        (c for c in element if etree.QName(c).namespace == namespace and etree.QName(c).localname in kinds),
        None,
    )


def connector_type(
    connector: etree._Element, file: Path
) -> tuple[str | None, str | None, tuple[int | None, ...], str | None] | None:
    """(signal type, unit, dimensions, ssc:Enumeration name) of a connector SSP 1.0 cannot describe
    (an FMI 3.0 type, or an array; an array without a type has None, the FMU variable's); None for
    an SSP 1.0 scalar connector. A dimension is its `size`, or None when a `sizeConnector` or the
    FMU gives it."""
    if connector.find(f"{{{SSD}}}Clock") is not None:
        raise ConfigurationError(f"ssd:Clock: {REFUSED['Clock']}", file=file, element=_label(connector))
    dimensions = tuple(
        int(d.get("size")) if d.get("size") is not None else None
        for d in connector.findall(f"{{{SSC}}}Dimension")
    )
    typed = _typed(connector, SSC)
    if typed is None:
        return (None, None, dimensions, None) if dimensions else None  # the FMU variable's type
    kind = etree.QName(typed).localname
    if kind in REFUSED:
        raise ConfigurationError(f"ssc:{kind}: {REFUSED[kind]}", file=file, element=_label(connector))
    if kind in ("Real", "Integer", "Boolean", "String", "Enumeration") and not dimensions:
        return None
    unit = (typed.get("unit") or None) if SIGNAL_TYPE[kind] == "Real" else None  # unit="": none
    enumeration = typed.get("name") if kind == "Enumeration" else None
    return SIGNAL_TYPE[kind], unit, dimensions, enumeration


def _number(text: str, kind: str, typed: etree._Element, file: Path) -> Value:
    if kind in ("Real", "Float64", "Float32"):
        value = float(text) if _DOUBLE.fullmatch(text) else math.nan
        if not math.isfinite(value):
            raise ConfigurationError(
                f"value {text!r} is not a finite number", file=file, element=_label(typed)
            )
        return value
    if kind == "Boolean":
        if text not in ("true", "false", "1", "0"):
            raise ConfigurationError(f"value {text!r} is not a boolean", file=file, element=_label(typed))
        return text in ("true", "1")
    if not _INTEGER.fullmatch(text):
        raise ConfigurationError(f"value {text!r} is not an integer", file=file, element=_label(typed))
    return int(text)


def parameter_value(
    parameter: etree._Element, file: Path
) -> tuple[str, tuple[Value, ...], str | None] | None:
    """(signal type, the values (one for a scalar), unit) of a parameter value SSP 1.0 cannot hold
    (an FMI 3.0 type or an array's values); None for an SSP 1.0 scalar value."""
    typed = _typed(parameter, SSV)
    if typed is None:
        return None
    kind = etree.QName(typed).localname
    if kind in REFUSED:
        raise ConfigurationError(f"ssv:{kind}: {REFUSED[kind]}", file=file, element=_label(parameter))
    texts = kind in ("String", "Enumeration")  # an item name is one text, like a String
    items = [v.get("value", "") for v in typed.findall(f"{{{SSV}}}Value")]
    if not items:
        text = typed.get("value")
        if text is None:
            return None  # the reader says what is missing
        items = [text] if texts else text.split()
    if (
        kind in ("Real", "Integer", "Boolean", "String", "Enumeration")
        and len(items) == 1
        and typed.get("value") is not None
    ):
        return None
    unit = (typed.get("unit") or None) if SIGNAL_TYPE[kind] == "Real" else None
    values = tuple(item if texts else _number(item.strip(), kind, typed, file) for item in items)
    return SIGNAL_TYPE[kind], values, unit
