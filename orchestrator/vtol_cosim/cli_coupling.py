"""The run options that choose input extrapolation and the adaptive step, and their parsing.

The master's modules (numpy) are imported only when a run is parsed, so that `--help` stays quick.
"""

from __future__ import annotations

import argparse

from vtol_cosim.cli_types import ascii_float, ascii_int, ascii_number
from vtol_cosim.errors import ConfigurationError


def add_coupling_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--extrapolation",
        type=ascii_int,
        default=0,
        metavar="0|1|2",
        help="order of the polynomial each coupled Real input is extrapolated with from its values at "
        "the last 1, 2 or 3 communication points (jacobi, adaptive; 0 = zero-order hold, the default)",
    )
    parser.add_argument(
        "--extrapolation-lead",
        type=ascii_float,
        metavar="STEPS",
        help="where in the step the extrapolated value is taken, in steps after t (default 0.5: "
        "the middle; docs/adaptive-step.md)",
    )
    parser.add_argument(
        "--extrapolate",
        action="append",
        default=[],
        metavar="Component.input=ORDER[@LEAD]",
        help="one input's own order (and lead), repeatable, e.g. --extrapolate Controller.z=2@1.5",
    )
    parser.add_argument(
        "--tolerance",
        type=ascii_float,
        metavar="TOL",
        help="adaptive: relative and absolute tolerance of each coupled input's one-step prediction "
        "(default 1e-4)",
    )
    for option, what in (
        ("--max-step", "longest step [s] (default 10 x --step)"),
        ("--min-step", "shortest step, the time quantum [s] (default --step / 10)"),
    ):
        parser.add_argument(option, type=ascii_float, metavar="H", help=f"adaptive: {what}")


def parse_input_extrapolation(text: str):
    """'Component.input=ORDER[@LEAD]' as an InputExtrapolation, or a one-line ConfigurationError."""
    from vtol_cosim.master.extrapolation import InputExtrapolation

    name, equals, value = text.partition("=")
    order_text, at, lead_text = value.partition("@")
    try:
        if not equals or "." not in name:
            raise ValueError
        order = int(ascii_number(int, order_text))
        lead = float(ascii_number(float, lead_text)) if at else None
    except ValueError:
        raise ConfigurationError(
            f"not Component.input=ORDER[@LEAD] in ASCII digits without '_': {text[:200]!r}",
            element="--extrapolate",
        ) from None
    return InputExtrapolation(name.strip(), order, lead)


def coupling_settings(args: argparse.Namespace):
    """The CouplingSettings the options give (the dataclasses' defaults where none is given)."""
    from vtol_cosim.master.coupling_settings import CouplingSettings, StepControl
    from vtol_cosim.master.extrapolation import ExtrapolationSettings

    given = {"lead": args.extrapolation_lead} if args.extrapolation_lead is not None else {}
    per_input = tuple(parse_input_extrapolation(text) for text in args.extrapolate)
    extrapolation = ExtrapolationSettings(args.extrapolation, per_input=per_input, **given)
    tolerance = {"tolerance": args.tolerance} if args.tolerance is not None else {}
    return CouplingSettings(
        extrapolation, StepControl(max_step=args.max_step, min_step=args.min_step, **tolerance)
    )
