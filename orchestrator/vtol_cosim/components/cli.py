"""`vtol-cosim contract`, `vtol-cosim check-fmu` and `vtol-cosim swap`: bring your own FMU.

`register(subparsers)` adds them to the main parser (nothing heavy imported until one runs);
their handlers raise the project's errors, which the main command prints as one line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from vtol_cosim.components.options import add_replace_options, replacements_from_args


def _contract(args: argparse.Namespace) -> int:
    from vtol_cosim.components.contract import contracts
    from vtol_cosim.components.docs import component_section, render
    from vtol_cosim.errors import ConfigurationError

    found = contracts()
    if args.component is not None and args.component not in found:
        raise ConfigurationError(
            f"no component {args.component!r} (components: {', '.join(found)})", element="contract"
        )
    chosen = found if args.component is None else {args.component: found[args.component]}
    if args.json:
        data = {name: c.to_json() for name, c in chosen.items()}
        print(json.dumps(data if args.component is None else data[args.component], indent=2))
    else:
        sys.stdout.write(
            render(chosen) if args.component is None else component_section(chosen[args.component])
        )
    return 0


def _swap(args: argparse.Namespace) -> int:
    from vtol_cosim.build.source import resolve_source
    from vtol_cosim.components.archive import write_swapped_archive
    from vtol_cosim.errors import ConfigurationError

    replacements = replacements_from_args(args)
    if not replacements:
        raise ConfigurationError("give at least one --replace COMPONENT=FILE.fmu", element="--replace")
    source = resolve_source(args.scenario)
    system = source.parent if source.is_file() and source.suffix.lower() == ".ssd" else source
    inputs = [system, *(r.fmu for r in replacements), *(Path(m) for m in args.replace_map if "=" not in m)]
    _check_out(Path(args.out), inputs)
    target = write_swapped_archive(source, replacements, Path(args.out))
    print(f"wrote {target}: {', '.join(f'{r.component} = {r.fmu.name}' for r in replacements)}")
    return 0


def _check_out(out: Path, inputs: list[Path]) -> None:
    """A ConfigurationError unless `out` may be written: a file name that fits, in an existing
    writable folder, not a folder, device, FIFO or socket (nor a link to one), and none of the
    files the command reads (the system, a file inside its folder, a --replace FMU, a mapping)."""
    import os

    from vtol_cosim.errors import ConfigurationError
    from vtol_cosim.outputs.files import check_file_path

    check_file_path(out, "--out")
    if not out.exists():
        return
    for given in inputs:
        read = [given, *(p for p in given.rglob("*") if p.is_file())] if given.is_dir() else [given]
        for path in read:
            if path.exists() and os.path.samefile(out, path):
                raise ConfigurationError(
                    f"--out is {path}, which this command reads: name another file", file=str(out)
                )


def _check_fmu(args: argparse.Namespace) -> int:
    from vtol_cosim.components.options import replacements_of
    from vtol_cosim.kit.report import run_kit

    report = run_kit(replacements_of([f"{args.role}={args.fmu}"], args.replace_map)[0])
    print(json.dumps(report.to_json(), indent=2) if args.json else report.text())
    return 0 if report.passed else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `contract`, `check-fmu` and `swap` to the main command's subparsers."""
    contract = subparsers.add_parser(
        "contract",
        help="what an FMU in a component's place must offer (docs/components.md)",
        description="The contract of one component (or all): inputs, outputs, parameters, units, frames, "
        "sign conventions, timing; from the SSD and our FMUs' modelDescriptions.",
    )
    contract.add_argument(
        "component", nargs="?", metavar="COMPONENT", help="a component of the SSD (default: all of them)"
    )
    contract.add_argument("--json", action="store_true", help="machine-readable")
    contract.set_defaults(handler=_contract)

    check = subparsers.add_parser(
        "check-fmu",
        help="check your FMU against a component's contract and fly the tests our own FMU passes",
        description="Contract check, then behavioural tests against independent references, each with "
        "its measured value and bound. Exit 0 only when all pass.",
    )
    check.add_argument("fmu", metavar="FILE.fmu")
    check.add_argument(
        "--as",
        dest="role",
        required=True,
        metavar="COMPONENT",
        help="the component it would replace: Plant, Wind, Controller, Trajectory or PayloadRelease",
    )
    check.add_argument(
        "--replace-map",
        action="append",
        default=[],
        metavar="NAME=YOURS|FILE",
        help="your FMU calls the contract's NAME YOURS (repeatable), or a FILE of such lines",
    )
    check.add_argument("--json", action="store_true", help="the report as JSON")
    check.set_defaults(handler=_check_fmu, replace=None)

    swap = subparsers.add_parser(
        "swap",
        help="write a scenario with your FMU in a component's place as an .ssp archive (libcosim runs it)",
        description="Check each --replace against its component's contract and write the swapped system "
        "as a self-contained .ssp archive.",
    )
    swap.add_argument("scenario", metavar="SCENARIO|PATH")
    add_replace_options(swap)
    swap.add_argument("--out", required=True, metavar="FILE.ssp", help="the archive to write")
    swap.set_defaults(handler=_swap)
