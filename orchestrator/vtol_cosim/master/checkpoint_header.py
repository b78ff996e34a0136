"""A checkpoint's header as untrusted input: every field's type and range checked, nothing more.

A checkpoint is a file from anywhere (docs/checkpoints.md). `check_header` is handed whatever
JSON the header line parsed to and either returns nothing or raises `HeaderError` naming the
first field that is missing, unknown, of the wrong type or out of range, so that no later code
meets a string where a number goes, a list where an object goes or a number of 10^300 steps.
"""

from __future__ import annotations

import math
import re
from typing import Any

COUNTERS = ("grid_steps", "communication_points", "initialization_iterations")
MAX_COUNT = 2**53  # more points, steps or sweeps than any run can make (a float counts them exactly)
MAX_TEXT = 4096  # characters of a name, GUID or version
MAX_PARAMETER_TEXT = 1 << 16  # characters of a String parameter's value
MAX_INTEGER = 2**64  # magnitude of an Integer parameter (UInt64 at most)
_SHA256 = re.compile(r"[0-9a-f]{64}")
HEADER_FIELDS = {
    "format", "vtol_cosim", "identity", "time", "counters", "states", "payload_bytes", "sha256",
}  # fmt: skip
IDENTITY_FIELDS = {"ssd_sha256", "components", "start", "step", "algorithm", "extrapolation", "parameters"}
COMPONENT_FIELDS = {"name", "guid", "fmu_sha256"}


class HeaderError(ValueError):
    """What is wrong with one field of a header (the caller names the file)."""


def check_header(header: Any) -> None:
    """Raise `HeaderError` unless `header` is a whole, well-typed checkpoint header (the format and
    version fields aside: the caller checks those first, a header of another format may differ)."""
    _fields(header, HEADER_FIELDS, "the header")
    _text(header["vtol_cosim"], "vtol_cosim")
    _digest(header["sha256"], "sha256")
    _count(header["payload_bytes"], "payload_bytes")
    _number(header["time"], "time")
    _fields(header["counters"], set(COUNTERS), "counters")
    for name in COUNTERS:
        _count(header["counters"][name], f"counters.{name}")
    _names(header["states"], "states")
    identity = header["identity"]
    _fields(identity, IDENTITY_FIELDS, "identity")
    _digest(identity["ssd_sha256"], "identity.ssd_sha256")
    _number(identity["start"], "identity.start")
    _number(identity["step"], "identity.step")
    if not identity["step"] > 0:
        raise HeaderError("identity.step is not positive")
    _text(identity["algorithm"], "identity.algorithm")
    _extrapolation(identity["extrapolation"])
    components = identity["components"]
    if not isinstance(components, list) or not components:
        raise HeaderError("identity.components is not a list of components")
    for k, component in enumerate(components):
        where = f"identity.components[{k}]"
        _fields(component, COMPONENT_FIELDS, where)
        _text(component["name"], f"{where}.name")
        if component["guid"] is not None:
            _text(component["guid"], f"{where}.guid")
        _digest(component["fmu_sha256"], f"{where}.fmu_sha256")
    _names([c["name"] for c in components], "identity.components' names")
    _parameters(identity["parameters"], [c["name"] for c in components])


def _fields(value: object, names: set[str], what: str) -> None:
    if not isinstance(value, dict):
        raise HeaderError(f"{what} is not an object")
    missing, unknown = names - value.keys(), value.keys() - names
    if missing or unknown:
        listed = ", ".join(sorted(missing)[:3]) or ", ".join(repr(n)[:40] for n in sorted(unknown)[:3])
        raise HeaderError(f"{what} {'lacks' if missing else 'has unknown fields'} {listed}")


def _text(value: object, what: str, limit: int = MAX_TEXT) -> None:
    if not isinstance(value, str) or not value or len(value) > limit:
        raise HeaderError(f"{what} is not a name (a string of 1 to {limit} characters)")


def _digest(value: object, what: str) -> None:
    if not isinstance(value, str) or not _SHA256.fullmatch(value):
        raise HeaderError(f"{what} is not a SHA-256 (64 hex digits)")


def _count(value: object, what: str) -> None:
    if type(value) is not int or not 0 <= value <= MAX_COUNT:
        raise HeaderError(f"{what} is not a whole number from 0 to 2^53")


def _number(value: Any, what: str) -> None:
    if not _finite(value):
        raise HeaderError(f"{what} is not a finite number")


def _names(value: object, what: str) -> None:
    if not isinstance(value, list):
        raise HeaderError(f"{what} is not a list of names")
    for name in value:
        _text(name, what)
    if len(set(value)) != len(value):
        raise HeaderError(f"{what} has a name twice")


def _extrapolation(value: Any) -> None:
    """None (no input extrapolation), or [order, lead, [[input, order, lead or None], ...]]."""
    if value is None:
        return
    what = "identity.extrapolation is not [order, lead, [[input, order, lead], ...]]"
    if not (isinstance(value, list) and len(value) == 3 and isinstance(value[2], list)):
        raise HeaderError(what)
    given = [["the run's", value[0], value[1]], *value[2]]
    for entry in given:
        if not (isinstance(entry, list) and len(entry) == 3):
            raise HeaderError(what)
        name, order, lead = entry
        if type(order) is not int or not 0 <= order <= 2 or not (lead is None or _finite(lead)):
            raise HeaderError(what)
        _text(name, "identity.extrapolation's input")


def _finite(value: Any) -> bool:
    return type(value) in (int, float) and math.isfinite(value) and abs(value) <= 1e300


def _parameters(parameters: object, components: list[str]) -> None:
    """{component: [[name, value], ...]} for each component: each value a Real (inf and NaN are
    Reals), Integer, Boolean or String."""
    if not isinstance(parameters, dict):
        raise HeaderError("identity.parameters is not an object")
    _fields(parameters, set(components), "identity.parameters")
    for component, pairs in parameters.items():
        where = f"identity.parameters.{component[:40]}"
        if not isinstance(pairs, list):
            raise HeaderError(f"{where} is not a list of [name, value]")
        for pair in pairs:
            if not (isinstance(pair, list) and len(pair) == 2):
                raise HeaderError(f"{where} is not a list of [name, value]")
            name, value = pair
            _text(name, f"{where} (a name)")
            if not _parameter_value(value):
                raise HeaderError(f"{where}.{name[:40]} is not a Real, Integer, Boolean or String value")
        _names([name for name, _ in pairs], where)


def _parameter_value(value: object) -> bool:
    if type(value) is bool:
        return True
    if type(value) is int:
        return abs(value) <= MAX_INTEGER
    return type(value) is float or type(value) is str and len(value) <= MAX_PARAMETER_TEXT
