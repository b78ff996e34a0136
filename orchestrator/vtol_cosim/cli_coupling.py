"""The options every flight takes (`run`, `paper`, `campaign`: stop, step, algorithm, coupling,
--set, --envelope), those that choose input extrapolation and the adaptive step, and their parsing.

The master's modules (numpy) are imported only when a run is parsed, so that `--help` stays quick.
"""

from __future__ import annotations

import argparse

from vtol_cosim.cli_types import ascii_float, ascii_int, ascii_number
from vtol_cosim.errors import ConfigurationError


def add_flight_options(parser: argparse.ArgumentParser, every: str = "") -> None:
    """--stop, --step, --algorithm, the coupling options, --set and --envelope (`every`: "every
    flight" where they apply to many)."""
    from vtol_cosim.master.registry import ALGORITHMS

    of = f" of {every}" if every else ""
    parser.add_argument(
        "--stop", type=ascii_float, metavar="S", help="stop time [s] (default: the SSD's, 300 s)"
    )
    parser.add_argument(
        "--step", type=ascii_float, metavar="H", help="communication step [s] (default: the SSD's, 0.01)"
    )
    parser.add_argument(
        "--algorithm",
        choices=tuple(ALGORITHMS),
        default="jacobi",
        help=f"coupling{of}: " + " or ".join(f"{name} ({a.summary})" for name, a in ALGORITHMS.items()),
    )
    add_coupling_options(parser)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="Component.parameter=value",
        help=f"override a parameter{of} (repeatable), e.g. --set Wind.W20=15.4",
    )
    parser.add_argument(
        "--envelope",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a limit of the flight envelope (repeatable; SI units): attitude_limit [rad, default the "
        "Controller's tilt_max], attitude_time [s, 1], altitude_band [m, 10], saturation_time [s, 2], "
        "takeoff_height [m, 1], omega_max, omega_min [rad/s, the Controller's]; a flight leaving it is lost",
    )


def add_coupling_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--extrapolation",
        type=ascii_int,
        metavar="0|1|2",
        help="order of the polynomial each coupled Real input is extrapolated with from its values at "
        "the last 1, 2 or 3 communication points (jacobi: default 0 = zero-order hold; adaptive: 1 or 2, "
        "default 1 with lead 0.75)",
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
        help="adaptive only: tolerance of each coupled input's one-step prediction (default 1e-4)",
    )
    for option, what in (
        ("--max-step", "longest step [s] (default 5 x --step)"),
        ("--min-step", "shortest step, the time quantum [s] (default --step / 10)"),
    ):
        parser.add_argument(option, type=ascii_float, metavar="H", help=f"adaptive only: {what}")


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
    from vtol_cosim.master.coupling_settings import ADAPTIVE_EXTRAPOLATION, CouplingSettings, StepControl
    from vtol_cosim.master.extrapolation import ExtrapolationSettings

    given = {"lead": args.extrapolation_lead} if args.extrapolation_lead is not None else {}
    per_input = tuple(parse_input_extrapolation(text) for text in args.extrapolate)
    algorithm = getattr(args, "algorithm", "jacobi")
    if args.extrapolation == 0 and algorithm == "adaptive":
        raise ConfigurationError(
            "adaptive needs order 1 or 2: at 0 its estimate is the hold's miss, which any ramp keeps "
            "over the tolerance",
            element="--extrapolation",
        )
    if algorithm == "adaptive":  # its defaults (master/coupling_settings.py: ADAPTIVE_EXTRAPOLATION)
        order = args.extrapolation if args.extrapolation is not None else ADAPTIVE_EXTRAPOLATION.order
        given = given or {"lead": ADAPTIVE_EXTRAPOLATION.lead}
    else:
        order = args.extrapolation if args.extrapolation is not None else 0
    extrapolation = ExtrapolationSettings(order, per_input=per_input, **given)
    extrapolation.check()
    if given and not extrapolation.active:
        raise ConfigurationError(
            "applies to extrapolated inputs only: give --extrapolation 1 or 2 or --extrapolate",
            element="--extrapolation-lead",
        )
    return CouplingSettings(
        extrapolation, StepControl(tolerance=args.tolerance, max_step=args.max_step, min_step=args.min_step)
    )
