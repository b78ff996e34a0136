"""Build every FMU of the project from its sources with pythonfmu, and pack the scenario archives.

Each FMU bundles its wrapper module, the shared `vtol_fmi` plumbing and the `vtol_physics` cores
(identical in every FMU, so that the interpreter pythonfmu shares per process may cache them once),
plus `resources/requirements.txt` naming what the host Python must provide. Where the sources are
read and the products written: paths.py (`dest_dir`/`fmu_dir`/`ssp_dir` None means its default).

Every product is written whole (under a temporary name beside it, then renamed:
reproducible.write_if_changed, outputs/files.atomic_file), and `ensure_scenario` builds under a
lock on the FMU folder: two commands started at once in a fresh installation both found the
FMUs stale, and one packed into its archive the FMU the other was still writing (a truncated
Wind.fmu, which every later command then refused).

Builds are reproducible and keyed by content (build/reproducible.py): an FMU's GUID is derived
from the content of everything it is made of, so an FMU is stale exactly when its GUID is not
the one its sources give now, and an archive when its entries are not the bytes it would hold;
what is current is never rewritten. The sources are the installation's own files (paths.py), and
the builder imports them, to make the modelDescription, in an isolated interpreter whenever this
one's import path would find other files first (a PYTHONPATH shadow, issue 27).
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import subprocess
import sys
import tempfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path

from vtol_cosim.build.reproducible import (
    content_key,
    fmu_guid,
    folder_parts,
    guid_of_key,
    reproducible_fmu,
    write_if_changed,
    zip_bytes,
)
from vtol_cosim.paths import __getattr__ as __getattr__  # BUNDLED_PACKAGES, WRAPPER_DIR, ... when asked
from vtol_cosim.paths import (
    build_dirs,
    bundled_packages,
    own_packages,
    scenario_dir,
    system_ssd,
    wrapper_dir,
)

HOST_REQUIREMENTS = "numpy>=1.24\n"
LOCK_NAME = ".build.lock"
BUILD_FORMAT = "vtol-cosim FMU build 1"  # part of every content key: change it when the way of building does
FMI2_OPTIONS = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}


@dataclass(frozen=True)
class FmuSource:
    """One FMU to build: its model identifier (the wrapper's class name) and its wrapper script."""

    model_identifier: str
    script: Path


def model_identifier_of(script: Path) -> str:
    """`vtol_payload_release.py` -> `PayloadRelease`: the class name each wrapper must define."""
    return "".join(part.capitalize() for part in script.stem.removeprefix("vtol_").split("_"))


def discover_fmu_sources() -> list[FmuSource]:
    """All wrappers `vtol_fmus/vtol_*.py` (found by file name; nothing is imported)."""
    return [FmuSource(model_identifier_of(s), s) for s in sorted(wrapper_dir().glob("vtol_*.py"))]


def check_wrapper(source: FmuSource) -> None:
    """Fail early, with the file named, unless the wrapper defines the expected VtolSlave subclass."""
    from vtol_fmi import VtolSlave

    module = importlib.import_module(f"vtol_fmus.{source.script.stem}")
    cls = getattr(module, source.model_identifier, None)
    if not (inspect.isclass(cls) and issubclass(cls, VtolSlave)):
        raise RuntimeError(f"{source.script}: must define class {source.model_identifier}(VtolSlave)")


def package_dir(name: str) -> Path:
    """Where an installed library (pythonfmu, pythonfmu3) is, found without importing it."""
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError(f"package {name} is not installed")
    return Path(next(iter(spec.submodule_search_locations))).resolve()


def fmu2_key(source: FmuSource) -> str:
    """The content key of the FMI 2.0 FMU of `source`: every file pythonfmu puts into it, and how."""
    return content_key(
        [
            (
                "format",
                f"{BUILD_FORMAT} fmi 2 {source.model_identifier} {sorted(FMI2_OPTIONS.items())}".encode(),
            ),
            ("requirements.txt", HOST_REQUIREMENTS.encode()),
            (source.script.name, source.script.read_bytes()),
            *(part for folder in bundled_packages() for part in folder_parts(folder.name, folder)),
            *folder_parts("pythonfmu", package_dir("pythonfmu")),
        ]
    )


def build_fmu(source: FmuSource, dest_dir: Path | None = None) -> Path:
    """Build one FMU into `dest_dir` and return its path (pythonfmu's builder is imported here: every
    `run` and `validate` imports this module, and only a build needs it)."""
    from pythonfmu.builder import FmuBuilder

    check_wrapper(source)
    dest_dir = build_dirs().fmus if dest_dir is None else dest_dir
    dest_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="vtol_build_") as tmp:
        requirements = Path(tmp) / "requirements.txt"
        requirements.write_text(HOST_REQUIREMENTS)
        built = FmuBuilder.build_FMU(
            source.script,
            dest=Path(tmp) / f"{source.model_identifier}.fmu",
            project_files=[*bundled_packages(), requirements],
            **FMI2_OPTIONS,
        )
        return install_fmu(Path(built), dest_dir / f"{source.model_identifier}.fmu", fmu2_key(source))


def install_fmu(built: Path, target: Path, key: str) -> Path:
    """Put the FMU pythonfmu wrote at `built` at `target`, reproducibly, its GUID from `key`
    (build/reproducible.py); a `target` with those bytes already is left alone."""
    write_if_changed(target, reproducible_fmu(built, guid_of_key(key)))
    return target


def output_dirs(fmi_version: int, root: Path | None = None) -> tuple[Path, Path]:
    """Where `vtol-cosim build` writes the FMUs and the archives (`paths.build_dirs(root)`): fmus/ and
    ssp/ for FMI 2.0 (the default), fmus/fmi3/ and ssp/fmi3/ for FMI 3.0."""
    dirs = build_dirs(root)
    return (dirs.fmus, dirs.ssp) if fmi_version == 2 else (dirs.fmus / "fmi3", dirs.ssp / "fmi3")


def fmu_key(source: FmuSource, fmi_version: int) -> str:
    """The content key of the FMU of `source` for FMI 2.0 or 3.0."""
    if fmi_version == 2:
        return fmu2_key(source)
    from vtol_cosim.build.fmi3 import fmu3_key

    return fmu3_key(source)


def _sources(names: list[str] | None) -> list[FmuSource]:
    """The named FMU sources (all when `names` is None or empty); unknown names are a ValueError."""
    sources = discover_fmu_sources()
    if names:
        unknown = sorted(set(names) - {s.model_identifier for s in sources})
        if unknown:
            raise ValueError(
                f"unknown FMU {', '.join(unknown)}; known: " + ", ".join(s.model_identifier for s in sources)
            )
        sources = [s for s in sources if s.model_identifier in names]
    return sources


def build_all(
    dest_dir: Path | None = None, names: list[str] | None = None, fmi_version: int = 2
) -> list[Path]:
    """Build the named FMUs (all when `names` is None) for FMI 2.0 or 3.0 that are missing or not
    of their current sources (`stale_fmus`), and return the paths of those built; the others are
    left as they are."""
    dest_dir = output_dirs(fmi_version)[0] if dest_dir is None else dest_dir
    wanted = {s.model_identifier for s in _sources(names)}
    stale = [name for name in stale_fmus(dest_dir, fmi_version) if name in wanted]
    if not stale:
        return []
    if not imports_own_sources():
        return _build_isolated(dest_dir, stale, fmi_version)
    from vtol_cosim.build.fmi3 import build_fmu3

    build = build_fmu if fmi_version == 2 else build_fmu3
    return [build(source, dest_dir) for source in _sources(stale)]


BUILDERS = ("pythonfmu", "pythonfmu3")  # their files go into the FMUs too


def _locations(name: str) -> list[Path]:
    """Where this interpreter imports package `name` from (already imported: from there)."""
    loaded = sys.modules.get(name)
    spec = loaded.__spec__ if loaded is not None else importlib.util.find_spec(name)
    return [] if spec is None else [Path(p).resolve() for p in spec.submodule_search_locations or []]


def _shadowing_folders() -> set[Path]:
    """Folders a shadow comes from: the PYTHONPATH entries and the current folder (what `python -I`
    leaves off the import path)."""
    entries = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    with suppress(OSError):  # a removed current folder shadows nothing
        entries.append(os.getcwd())
    return {Path(p).resolve() for p in entries}


def imports_own_sources() -> bool:
    """Whether this interpreter imports the FMU source packages from the installation's own folders
    and the builders (pythonfmu, pythonfmu3) from elsewhere than PYTHONPATH or the current folder,
    where others of the same names would be found first."""
    if any(_locations(name) != [folder.resolve()] for name, folder in own_packages().items()):
        return False
    shadows = _shadowing_folders()
    return all(len(found) == 1 and found[0].parent not in shadows for found in map(_locations, BUILDERS))


def _build_isolated(dest_dir: Path, names: list[str], fmi_version: int) -> list[Path]:
    """Build in a fresh interpreter that reads no PYTHONPATH and not the current folder (`python -I`),
    so that it imports the installation's own files; it refuses to build if even it does not."""
    command = [
        sys.executable,
        "-I",
        "-m",
        "vtol_cosim.build.isolated",
        str(dest_dir),
        str(fmi_version),
        *names,
    ]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        lines = (done.stderr or done.stdout or f"exit code {done.returncode}").strip().splitlines()
        raise RuntimeError(f"building {', '.join(names)} in an isolated interpreter failed: {lines[-1]}")
    return [Path(line) for line in done.stdout.splitlines() if line]


# -- SSP archives, one per scenario ------------------------------------------------------------


def scenario_names() -> list[str]:
    """Scenarios are the folders of `scenarios/` beside the SSD, each holding `<Component>.ssv` sets."""
    folder = scenario_dir()
    return sorted(p.name for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []


def scenario_description(name: str) -> list[tuple[str, str]]:
    """What a scenario's parameter sets say they do, as (component, description), the set of
    PayloadRelease (what a scenario is about: its releases) first, for `vtol-cosim list`."""
    from vtol_cosim.ssp.reader import parse_xml

    ssvs = sorted((scenario_dir() / name).glob("*.ssv"), key=lambda p: (p.stem != "PayloadRelease", p.stem))
    described = [(p.stem, parse_xml(p).get("description", "")) for p in ssvs]
    return [(component, text) for component, text in described if text]


def archive_path(name: str, ssp_dir: Path | None = None) -> Path:
    return (build_dirs().ssp if ssp_dir is None else ssp_dir) / f"{name}.ssp"


def _scenario_ssd(name: str) -> tuple[bytes, list[Path], list[str]]:
    """The system SSD with the scenario's parameter sets bound, the .ssv files, and the FMU sources."""
    from lxml import etree

    from vtol_cosim.ssp.reader import NAMESPACES, parse_xml

    root = parse_xml(system_ssd())
    root.set("name", name)
    ssvs = sorted((scenario_dir() / name).glob("*.ssv"))
    components = {
        c.get("name"): c for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NAMESPACES)
    }
    for ssv in ssvs:
        component = components.get(ssv.stem)
        if component is None:
            raise ValueError(f"{ssv}: no component '{ssv.stem}' in {system_ssd()}")
        bindings = etree.Element(f"{{{NAMESPACES['ssd']}}}ParameterBindings")
        etree.SubElement(bindings, f"{{{NAMESPACES['ssd']}}}ParameterBinding", source=f"resources/{ssv.name}")
        annotations = component.find("ssd:Annotations", NAMESPACES)
        if annotations is not None:
            annotations.addprevious(bindings)
        else:
            component.append(bindings)
    etree.indent(root, space="  ")
    text = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
    return text, ssvs, [c.get("source") for c in components.values()]


def scenario_entries(name: str, fmu_dir: Path | None = None) -> list[tuple[str, bytes]]:
    """The entries of the scenario archive in order: the SSD at the root, FMUs and .ssv under resources/;
    SSP 1.0 for FMI 2.0 FMUs, SSP 2.0 (with the FMUs' FMI 3.0 types) for FMI 3.0 ones."""
    from vtol_cosim.build.ssp2_archive import all_fmi3, ssp2_files

    if name not in scenario_names():
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(scenario_names())}")
    ssd, ssvs, sources = _scenario_ssd(name)
    fmu_dir = build_dirs().fmus if fmu_dir is None else fmu_dir
    fmus = [fmu_dir / Path(s).name for s in sources]
    missing = [str(f) for f in fmus if not f.is_file()]
    if missing:
        raise FileNotFoundError(
            f"cannot pack scenario {name!r}: missing {', '.join(missing)} (vtol-cosim build)"
        )
    sets = [s.read_bytes() for s in ssvs]
    if all_fmi3(fmus):  # FMI 3.0 FMUs: an SSP 2.0 archive with their types (build/ssp2_archive.py)
        ssd, sets = ssp2_files(ssd, ssvs, fmu_dir)
    entries = [("SystemStructure.ssd", ssd)]
    entries += [(f"resources/{f.name}", f.read_bytes()) for f in fmus]
    entries += [(f"resources/{s.name}", data) for s, data in zip(ssvs, sets)]
    return entries


def pack_scenario(name: str, fmu_dir: Path | None = None, ssp_dir: Path | None = None) -> Path:
    """Write the self-contained `ssp_dir/<name>.ssp` (`scenario_entries`), unless it holds those bytes.

    The archive's bytes depend only on its contents (fixed entry times and order).
    """
    return _pack(name, fmu_dir, ssp_dir)[0]


def _pack(name: str, fmu_dir: Path | None, ssp_dir: Path | None) -> tuple[Path, bool]:
    target = archive_path(name, ssp_dir)
    return target, write_if_changed(target, zip_bytes(scenario_entries(name, fmu_dir)))


def pack_all(fmu_dir: Path | None = None, ssp_dir: Path | None = None) -> list[Path]:
    """Pack every scenario's archive; returns those written (the others held their bytes already)."""
    packed = [_pack(name, fmu_dir, ssp_dir) for name in scenario_names()]
    return [path for path, written in packed if written]


def stale_fmus(fmu_dir: Path | None = None, fmi_version: int = 2) -> list[str]:
    """Model identifiers whose FMU is missing or not built from the current sources: its GUID is not
    the one their content gives (build/reproducible.py), whatever the files' times."""
    fmu_dir = build_dirs().fmus if fmu_dir is None else fmu_dir
    return [
        source.model_identifier
        for source in discover_fmu_sources()
        if fmu_guid(fmu_dir / f"{source.model_identifier}.fmu") != guid_of_key(fmu_key(source, fmi_version))
    ]


def ensure_scenario(name: str, fmu_dir: Path | None = None, ssp_dir: Path | None = None) -> Path:
    """The scenario's archive, building stale FMUs first and repacking it if it does not hold exactly
    what it would be packed from now."""
    defaults = build_dirs()
    fmu_dir = defaults.fmus if fmu_dir is None else fmu_dir
    ssp_dir = defaults.ssp if ssp_dir is None else ssp_dir
    with build_lock(fmu_dir):
        build_all(fmu_dir)
        target = archive_path(name, ssp_dir)
        entries = scenario_entries(name, fmu_dir)
        if not _holds(target, entries):
            write_if_changed(target, zip_bytes(entries))
    return target


@contextmanager
def build_lock(folder: Path) -> Iterator[None]:
    """One build at a time in `folder`, across processes (an advisory lock on `folder/.build.lock`);
    where there is no fcntl (Windows) none is taken: every file is still written whole."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / LOCK_NAME, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file is closed
        yield


def _holds(archive: Path, entries: list[tuple[str, bytes]]) -> bool:
    """Whether `archive` holds exactly these entries, in this order (names, sizes and CRC-32 of the
    content, from its central directory: no entry is unpacked). An archive packed from an FMU still
    being written, or from an older build, is packed again."""
    import zipfile

    try:
        with zipfile.ZipFile(archive) as zf:
            held = [(i.filename, i.file_size, i.CRC) for i in zf.infolist()]
    except (OSError, zipfile.BadZipFile):
        return False
    return held == [(name, len(data), zlib.crc32(data)) for name, data in entries]
