"""Build every FMU of the project from its sources with pythonfmu, and pack the scenario archives.

Each FMU bundles its wrapper module, the shared `vtol_fmi` plumbing and the `vtol_physics` cores
(identical in every FMU, so that the interpreter pythonfmu shares per process may cache them once),
plus `resources/requirements.txt` naming what the host Python must provide. Where the sources are
read and the products written: paths.py (`dest_dir`/`fmu_dir`/`ssp_dir` None means its default).

Every product is written whole (under a temporary name beside it, then renamed: `install_file`,
outputs/files.atomic_file), and `ensure_scenario` builds under a lock on the FMU folder: two
commands started at once in a fresh installation both found the FMUs stale, and one packed into
its archive the FMU the other was still writing (a truncated Wind.fmu, which every later command
then refused).
"""

from __future__ import annotations

import importlib
import inspect
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from vtol_cosim.outputs.files import atomic_file
from vtol_cosim.paths import BUNDLED_PACKAGES, SCENARIO_DIR, SYSTEM_SSD, WRAPPER_DIR, build_dirs

HOST_REQUIREMENTS = "numpy>=1.24\n"
LOCK_NAME = ".build.lock"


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
    return [FmuSource(model_identifier_of(s), s) for s in sorted(WRAPPER_DIR.glob("vtol_*.py"))]


def check_wrapper(source: FmuSource) -> None:
    """Fail early, with the file named, unless the wrapper defines the expected VtolSlave subclass."""
    from vtol_fmi import VtolSlave

    module = importlib.import_module(f"vtol_fmus.{source.script.stem}")
    cls = getattr(module, source.model_identifier, None)
    if not (inspect.isclass(cls) and issubclass(cls, VtolSlave)):
        raise RuntimeError(f"{source.script}: must define class {source.model_identifier}(VtolSlave)")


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
            project_files=[*BUNDLED_PACKAGES, requirements],
            canGetAndSetFMUstate=True,
            canSerializeFMUstate=True,
        )
        return install_file(Path(built), dest_dir / f"{source.model_identifier}.fmu")


def install_file(built: Path, target: Path) -> Path:
    """Put `built` at `target` whole: a process reading `target` meanwhile (another command packing
    an archive from it) sees the old file or the new one, never a part of it."""
    with built.open("rb") as source, atomic_file(target) as stream:
        shutil.copyfileobj(source, stream)
    return target


def output_dirs(fmi_version: int, root: Path | None = None) -> tuple[Path, Path]:
    """Where `vtol-cosim build` writes the FMUs and the archives (`paths.build_dirs(root)`): fmus/ and
    ssp/ for FMI 2.0 (the default), fmus/fmi3/ and ssp/fmi3/ for FMI 3.0."""
    dirs = build_dirs(root)
    return (dirs.fmus, dirs.ssp) if fmi_version == 2 else (dirs.fmus / "fmi3", dirs.ssp / "fmi3")


def build_all(
    dest_dir: Path | None = None, names: list[str] | None = None, fmi_version: int = 2
) -> list[Path]:
    """Build the named FMUs (all when `names` is None) for FMI 2.0 or 3.0 and return their paths."""
    from vtol_cosim.build.fmi3 import build_fmu3

    build = build_fmu if fmi_version == 2 else build_fmu3
    dest_dir = output_dirs(fmi_version)[0] if dest_dir is None else dest_dir
    sources = discover_fmu_sources()
    if names:
        unknown = sorted(set(names) - {s.model_identifier for s in sources})
        if unknown:
            raise ValueError(
                f"unknown FMU {', '.join(unknown)}; known: " + ", ".join(s.model_identifier for s in sources)
            )
        sources = [s for s in sources if s.model_identifier in names]
    return [build(source, dest_dir) for source in sources]


# -- SSP archives, one per scenario ------------------------------------------------------------
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


def scenario_names() -> list[str]:
    """Scenarios are the folders of `scenarios/` beside the SSD, each holding `<Component>.ssv` sets."""
    return sorted(p.name for p in SCENARIO_DIR.iterdir() if p.is_dir()) if SCENARIO_DIR.is_dir() else []


def scenario_description(name: str) -> str:
    """The descriptions of a scenario's parameter sets, joined (for `vtol-cosim list`)."""
    from vtol_cosim.ssp.reader import parse_xml

    texts = [parse_xml(p).get("description", "") for p in sorted((SCENARIO_DIR / name).glob("*.ssv"))]
    return "; ".join(t for t in texts if t)


def archive_path(name: str, ssp_dir: Path | None = None) -> Path:
    return (build_dirs().ssp if ssp_dir is None else ssp_dir) / f"{name}.ssp"


def _scenario_ssd(name: str) -> tuple[bytes, list[Path], list[str]]:
    """The system SSD with the scenario's parameter sets bound, the .ssv files, and the FMU sources."""
    from lxml import etree

    from vtol_cosim.ssp.reader import NAMESPACES, parse_xml

    root = parse_xml(SYSTEM_SSD)
    root.set("name", name)
    ssvs = sorted((SCENARIO_DIR / name).glob("*.ssv"))
    components = {
        c.get("name"): c for c in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NAMESPACES)
    }
    for ssv in ssvs:
        component = components.get(ssv.stem)
        if component is None:
            raise ValueError(f"{ssv}: no component '{ssv.stem}' in {SYSTEM_SSD}")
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


def pack_scenario(name: str, fmu_dir: Path | None = None, ssp_dir: Path | None = None) -> Path:
    """Write the self-contained `ssp_dir/<name>.ssp`: the SSD at the root, FMUs and .ssv under resources/;
    SSP 1.0 for FMI 2.0 FMUs, SSP 2.0 (with the FMUs' FMI 3.0 types) for FMI 3.0 ones.

    The archive's bytes depend only on its contents (fixed entry times and order).
    """
    import zipfile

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
    target = archive_path(name, ssp_dir)
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(target) as stream, zipfile.ZipFile(stream, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        entries = [("SystemStructure.ssd", ssd)]
        entries += [(f"resources/{f.name}", f.read_bytes()) for f in fmus]
        entries += [(f"resources/{s.name}", data) for s, data in zip(ssvs, sets)]
        for entry, data in entries:
            info = zipfile.ZipInfo(entry, _ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)
    return target


def pack_all(fmu_dir: Path | None = None, ssp_dir: Path | None = None) -> list[Path]:
    return [pack_scenario(name, fmu_dir, ssp_dir) for name in scenario_names()]


def _newest(paths: list[Path]) -> float:
    return max((p.stat().st_mtime for p in paths if p.exists()), default=0.0)


def _fmu_inputs(source: FmuSource) -> list[Path]:
    return [source.script, *(f for d in BUNDLED_PACKAGES for f in d.rglob("*.py"))]


def stale_fmus(fmu_dir: Path | None = None) -> list[str]:
    """Model identifiers whose FMU is missing or older than its wrapper or the bundled packages."""
    fmu_dir = build_dirs().fmus if fmu_dir is None else fmu_dir
    stale = []
    for source in discover_fmu_sources():
        fmu = fmu_dir / f"{source.model_identifier}.fmu"
        if not fmu.exists() or fmu.stat().st_mtime < _newest(_fmu_inputs(source)):
            stale.append(source.model_identifier)
    return stale


def ensure_scenario(name: str, fmu_dir: Path | None = None, ssp_dir: Path | None = None) -> Path:
    """The scenario's archive, building stale FMUs and repacking first if anything it holds is newer."""
    defaults = build_dirs()
    fmu_dir = defaults.fmus if fmu_dir is None else fmu_dir
    ssp_dir = defaults.ssp if ssp_dir is None else ssp_dir
    with build_lock(fmu_dir):
        stale = stale_fmus(fmu_dir)
        if stale:
            build_all(fmu_dir, stale)
        target = archive_path(name, ssp_dir)
        inputs = [SYSTEM_SSD, *(SCENARIO_DIR / name).glob("*.ssv"), *fmu_dir.glob("*.fmu")]
        if not target.exists() or target.stat().st_mtime < _newest(inputs) or not _holds(target, fmu_dir):
            pack_scenario(name, fmu_dir, ssp_dir)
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


def _holds(archive: Path, fmu_dir: Path) -> bool:
    """Whether every FMU in `archive` has the size of the FMU of that name in `fmu_dir`: an archive
    packed from an FMU still being written (before every file was written whole) is packed again."""
    import zipfile

    try:
        with zipfile.ZipFile(archive) as zf:
            sizes = {Path(i.filename).name: i.file_size for i in zf.infolist() if i.filename.endswith(".fmu")}
    except (OSError, zipfile.BadZipFile):
        return False
    return all(
        (fmu_dir / name).is_file() and (fmu_dir / name).stat().st_size == size for name, size in sizes.items()
    )
