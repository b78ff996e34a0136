"""Boolean, Integer and Enumeration mapping transformations on connections (SSP 1.0 §4.5.2.2-4),
resolved once into one table from the start FMU's value to the end FMU's.

"The mapping does not have to be complete ... values not mapped by a mapping entry are kept
unchanged." A connection's way may pass several (one per connection, through nested systems):
they apply in turn. An Enumeration value is an item (§4.5.1.5): an EnumerationMappingTransformation
maps item names, and the table goes from the start FMU's number of each item to the end FMU's number
of the item it becomes, so two FMUs that number the items differently are connected right.
"""

from __future__ import annotations

from fmpy.model_description import ModelVariable

from vtol_cosim.plan.model_description import FmuInfo
from vtol_cosim.ssp.reader import (
    Connection,
    LinearTransformation,
    MappingTransformation,
    Transformation,
    Value,
)

Table = tuple[tuple[int, int], ...]  # (value from the start FMU, value into the end FMU)


def items(variable: ModelVariable) -> dict[str, int]:
    """Item name -> value of an FMU Enumeration variable's type (FMI 2.0 and 3.0)."""
    declared = getattr(variable.declaredType, "items", None) or []
    return {item.name: int(item.value) for item in declared}


def refusal(
    transformations: tuple[Transformation, ...], type_name: str, numbered: bool = False
) -> str | None:
    """Why a transformation of `transformations` cannot apply to a `type_name` value (Real, Integer,
    Boolean, String, or Enumeration when both ends are), or None. LinearTransformation: Real only;
    a mapping: its own type only, and an IntegerMappingTransformation on Enumerations too (§4.5.2.3)
    where they are `numbered` (an FMU's numbers; not an ssv:Enumeration's item names)."""
    on = f"on {'an' if type_name[0] in 'AEIOU' else 'a'} {type_name} connection"
    for transformation in transformations:
        if isinstance(transformation, LinearTransformation):
            if type_name != "Real":
                return f"ssc:LinearTransformation {on} (Real only)"
        elif transformation.type_name != type_name and not (
            numbered and (transformation.type_name, type_name) == ("Integer", "Enumeration")
        ):
            return f"ssc:{transformation.type_name}MappingTransformation {on}"
    return None


def chained(transformations: tuple[Transformation, ...], value: Value) -> Value:
    """`value` through every mapping of `transformations` in turn (a linear one is no mapping)."""
    for transformation in transformations:
        if isinstance(transformation, MappingTransformation):
            value = transformation(value)
    return value


def connection_type(connection: Connection, start_info: FmuInfo, end_info: FmuInfo) -> str:
    """The type a connection carries: its FMU variables' SSP type, Enumeration when both are."""
    start = start_info.variables[connection.start_connector]
    end = end_info.variables[connection.end_connector]
    if start.type == "Enumeration" and end.type == "Enumeration":
        return "Enumeration"
    return start_info.variable_type(start)


def connection_table(connection: Connection, start_info: FmuInfo, end_info: FmuInfo) -> Table | None:
    """The table a connection's values go through (None: they pass as they are). Raises ValueError
    naming what does not fit: a transformation of another type, an item the end FMU lacks."""
    kind = connection_type(connection, start_info, end_info)
    why = refusal(connection.transformations, kind, numbered=True)
    if why:
        raise ValueError(why)
    mappings = tuple(t for t in connection.transformations if isinstance(t, MappingTransformation))
    if kind == "Enumeration" and any(m.type_name == "Integer" for m in mappings):
        return _number_table(connection, start_info, end_info, mappings)
    if kind == "Enumeration":
        return _item_table(connection, start_info, end_info, mappings)
    if not mappings:
        return None
    return _value_table(mappings)


def _value_table(mappings: tuple[MappingTransformation, ...]) -> Table:
    """Every source value of the mappings -> its value after all of them (any other stays)."""
    sources = dict.fromkeys(source for m in mappings for source, _ in m.pairs)
    return tuple((int(s), int(chained(mappings, s))) for s in sources)


def _number_table(
    connection: Connection,
    start_info: FmuInfo,
    end_info: FmuInfo,
    mappings: tuple[MappingTransformation, ...],
) -> Table:
    """IntegerMappingTransformations on an Enumeration connection (§4.5.2.3): the items' numbers,
    which must then be the same in both FMUs (else which numbers the table means is not defined);
    "the source value MUST be a valid enumeration value" and so must every resulting target."""
    start = start_info.variables[connection.start_connector]
    end = end_info.variables[connection.end_connector]
    if any(m.type_name != "Integer" for m in mappings):
        raise ValueError("Integer and Enumeration mapping transformations on one Enumeration connection")
    numbers = items(start)
    if items(end) != numbers:
        raise ValueError(
            "ssc:IntegerMappingTransformation on an Enumeration connection between FMUs that number "
            "the items differently (which numbers it maps is not defined)"
        )
    table = _value_table(mappings)
    valid = set(numbers.values())
    wrong = next((v for pair in table for v in pair if v not in valid), None)
    if wrong is not None:
        raise ValueError(f"{wrong} is not the number of an item of the enumeration ({', '.join(numbers)})")
    return table


def _item_table(
    connection: Connection,
    start_info: FmuInfo,
    end_info: FmuInfo,
    mappings: tuple[MappingTransformation, ...],
) -> Table | None:
    """Start number -> end number of every item of the start FMU's enumeration, mapped by name;
    None when every number stays (no mapping, and both FMUs number the items alike)."""
    start = start_info.variables[connection.start_connector]
    end = end_info.variables[connection.end_connector]
    end_items = items(end)
    pairs = []
    for name, number in items(start).items():
        mapped = str(chained(mappings, name))
        if mapped not in end_items:
            raise ValueError(
                f"item '{mapped}' is not an item of {end_info.path.name}'s enumeration "
                f"{getattr(end.declaredType, 'name', '')!r} ({', '.join(end_items) or 'no items'})"
            )
        pairs.append((number, end_items[mapped]))
    return None if all(s == t for s, t in pairs) else tuple(pairs)
