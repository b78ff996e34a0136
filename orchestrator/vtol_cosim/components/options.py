"""The command-line options `--replace NAME=FILE.fmu` and `--replace-map` (run, paper, campaign, swap)."""

from __future__ import annotations

import argparse
import dataclasses
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from vtol_cosim.errors import ConfigurationError

MAX_MAP_BYTES = 1 << 20  # a mapping file names a component's variables: a megabyte is thousands of pairs

if TYPE_CHECKING:  # the command line imports this module for its options: nothing heavy
    from vtol_cosim.components.swap import Replacement


def add_replace_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--replace",
        action="append",
        default=[],
        metavar="COMPONENT=FILE.fmu",
        help="fly your own FMU in a component's place (repeatable), checked against the component's "
        "contract first (`vtol-cosim contract COMPONENT`)",
    )
    parser.add_argument(
        "--replace-map",
        action="append",
        default=[],
        metavar="[COMPONENT.]NAME=YOURS|FILE",
        help="the replacement calls the contract's NAME YOURS (repeatable; COMPONENT may be left out "
        "with one --replace); or a FILE of such lines (# comments)",
    )


def _pairs(text: str) -> list[str]:
    """`text` itself if it is a NAME=YOURS pair, else the pairs in the file it names: lines of
    [COMPONENT.]NAME=YOURS (# comments), or a .json object {"NAME": "YOURS"} or
    {"COMPONENT": {"NAME": "YOURS"}}."""
    if "=" in text:
        return [text]
    path = Path(text)
    content = _read_map(path, text)
    if path.suffix.lower() == ".json":
        return _json_pairs(content, text)
    lines = (line.split("#", 1)[0].strip() for line in content.splitlines())
    return [line for line in lines if line]


def _read_map(path: Path, text: str) -> str:
    """The text of mapping file `path`: a regular file of at most MAX_MAP_BYTES, opened without
    blocking (a FIFO is never waited on, a device never read without end)."""
    import os
    import stat

    def refused(why: str) -> ConfigurationError:
        return ConfigurationError(
            f"neither NAME=YOURS nor a readable mapping file ({why})", element=f"--replace-map {text}"
        )

    flags = (
        os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    )
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            raise refused("not a regular file: a folder, FIFO or device")
        fd = os.open(path, flags)
    except (OSError, ValueError) as error:
        raise refused(getattr(error, "strerror", None) or str(error)) from None
    with os.fdopen(fd, "rb") as stream:
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # swapped for something else after the look
            raise refused("not a regular file: a folder, FIFO or device")
        try:
            data = stream.read(MAX_MAP_BYTES + 1)
        except OSError as error:
            raise refused(error.strerror or str(error)) from None
    if len(data) > MAX_MAP_BYTES:
        raise refused(f"larger than {MAX_MAP_BYTES // 2**20} MiB")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise refused(f"not UTF-8: {error.reason} at byte {error.start}") from None


def _json_pairs(content: str, text: str) -> list[str]:
    import json

    try:
        data = json.loads(content)
    except (ValueError, RecursionError) as error:  # RecursionError: JSON nested thousands deep
        why = "nested too deeply" if isinstance(error, RecursionError) else str(error)
        raise ConfigurationError(f"not JSON: {why}", element=f"--replace-map {text}") from None
    pairs: list[str] = []
    for key, value in data.items() if isinstance(data, dict) else [(None, data)]:
        if isinstance(value, dict) and all(isinstance(v, str) for v in value.values()):
            pairs += [f"{key}.{name}={own}" for name, own in value.items()]
        elif isinstance(key, str) and isinstance(value, str):
            pairs.append(f"{key}={value}")
        else:
            raise ConfigurationError(
                'expected {"NAME": "YOURS"} or {"COMPONENT": {"NAME": "YOURS"}}',
                element=f"--replace-map {text}",
            )
    return pairs


def replacements_of(replace: list[str], replace_map: list[str]) -> tuple[Replacement, ...]:
    """The Replacements `--replace` and `--replace-map` give."""
    from vtol_cosim.components.swap import Replacement, as_replacements

    replacements: dict[str, Replacement] = {}
    for text in replace:
        component, sep, fmu = text.partition("=")
        if not sep or not component.strip() or not fmu.strip():
            raise ConfigurationError(f"expected COMPONENT=FILE.fmu, not {text!r}", element="--replace")
        name = component.strip()
        if name in replacements:
            raise ConfigurationError(f"{name} is replaced twice", element=f"--replace {name}")
        replacements[name] = Replacement(name, Path(fmu.strip()))
    for text in replace_map:
        for pair in _pairs(text):
            left, sep, own = pair.partition("=")
            component, dot, name = left.strip().rpartition(".")
            if not dot:
                if len(replacements) != 1:
                    raise ConfigurationError(
                        f"{pair!r}: say which component (COMPONENT.NAME=YOURS) with "
                        f"{len(replacements)} --replace",
                        element="--replace-map",
                    )
                component = next(iter(replacements))
            if not sep or not name or not own.strip() or component not in replacements:
                raise ConfigurationError(
                    f"{pair!r}: expected [COMPONENT.]NAME=YOURS for a component given with --replace",
                    element="--replace-map",
                )
            replacement = replacements[component]
            names = (*replacement.names, (name, own.strip()))
            replacements[component] = dataclasses.replace(replacement, names=names)
    return as_replacements(list(replacements.values()))


def replacements_from_args(args: argparse.Namespace) -> tuple[Replacement, ...]:
    return replacements_of(getattr(args, "replace", []), getattr(args, "replace_map", []))


@contextmanager
def swapped_source(args: argparse.Namespace, folder: Path) -> Iterator[tuple[str | Path, str | None]]:
    """(`args.scenario`, None), or with --replace the swapped system packed as
    `folder/swapped-<hash>.ssp` and the label naming it (`calm with Controller=C.fmu (swapped-<hash>)`):
    a campaign's workers read one archive; its name changes with what it holds, so a folder of
    flights with one replacement is never resumed with another. Refused (ConfigurationError) while
    the block runs, the archive and the folders made for it are removed again: a refused command
    leaves nothing behind (the same command packs the same bytes again)."""
    replacements = replacements_from_args(args)
    if not replacements:
        yield args.scenario, None
        return
    import hashlib
    import tempfile

    from vtol_cosim.build.fmus import scenario_names
    from vtol_cosim.build.source import resolve_source
    from vtol_cosim.components.archive import write_swapped_archive
    from vtol_cosim.outputs.files import check_encodable, check_fits, write_atomic

    source = resolve_source(args.scenario)
    with tempfile.TemporaryDirectory(prefix="vtol_swap_") as tmp:
        packed = write_swapped_archive(source, replacements, Path(tmp) / "swapped.ssp")
        data = packed.read_bytes()
    target = folder / f"swapped-{hashlib.sha256(data).hexdigest()[:12]}.ssp"
    swaps = ", ".join(f"{r.component}={r.fmu.name}" for r in replacements)
    named = str(args.scenario) in scenario_names()
    label = f"{args.scenario if named else source.resolve()} with {swaps} ({target.stem})"
    check_encodable(folder)
    check_fits(target, "the output folder")
    made = [p for p in (folder, *folder.parents) if not os.path.lexists(p)]
    created = not os.path.lexists(target)
    if created:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise ConfigurationError(
                f"cannot create the output folder: {error.strerror}", file=folder
            ) from None
        write_atomic(target, data)
    try:
        yield target, label
    except ConfigurationError:
        if created:
            target.unlink(missing_ok=True)
            for made_folder in made:  # innermost first; one another command wrote into stays
                try:
                    made_folder.rmdir()
                except OSError:
                    break
        raise
