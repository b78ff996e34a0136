"""Where vtol-cosim reads its inputs and writes what it builds, in a clone or installed from a wheel.

Inputs, read only:
- the FMU sources are the packages `vtol_fmus`, `vtol_physics`, `vtol_fmi` and `vtol_fmi3` this
  installation holds: the clone's `sources/` (pip install -e .), else the folders beside
  `vtol_cosim` (a wheel's site-packages). Never where the import path finds them: a `vtol_physics`
  on PYTHONPATH or in the current folder would otherwise be built into the installation's FMUs
  (issue 27's poisoned cache; build/fmus.py builds in an isolated interpreter if imports would);
- the SSD and the scenarios' parameter sets are the clone's `ssp/`, or the copy a wheel carries
  as `vtol_cosim/ssp_data/`.

Build products (FMUs, SSP archives) go by default to the clone's `fmus/` and `ssp/` when the
command runs inside the clone this package is installed from; anywhere else (a wheel, or an
editable install used from another folder or another clone) to a cache folder of the user, one
per installation, so that nothing is ever written into site-packages or into someone else's clone.

Each place is computed when asked (a few stat calls), never at import: nothing here is state. The
upper-case names (`CHECKOUT`, `SYSTEM_SSD`, ...) are those functions' answers, kept for the code and
tests that import them.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vtol_cosim import __version__

PACKAGE_DIR = Path(__file__).resolve().parent
SCHEMA_DIR = PACKAGE_DIR / "ssp" / "schemas"


def checkout() -> Path | None:
    """The clone this package runs from (an editable install), or None (installed from a wheel)."""
    root = PACKAGE_DIR.parents[1]
    markers = (root / "pyproject.toml", root / "ssp" / "SystemStructure.ssd", root / "sources" / "vtol_fmus")
    return root if all(marker.exists() for marker in markers) else None


def source_package(name: str) -> Path:
    """The folder of one of the FMU source packages of this installation (not found on the import
    path: see the module docstring)."""
    clone = checkout()
    folder = (clone / "sources" / name) if clone is not None else PACKAGE_DIR.parent / name
    if not (folder / "__init__.py").is_file():
        raise RuntimeError(f"package {name} is not installed with vtol-cosim (looked for {folder})")
    return folder


def wrapper_dir() -> Path:
    """The FMUs' wrapper scripts (`vtol_fmus`)."""
    return source_package("vtol_fmus")


def bundled_packages() -> tuple[Path, Path]:
    """The packages every FMU bundles: `vtol_physics`, `vtol_fmi`."""
    return (source_package("vtol_physics"), source_package("vtol_fmi"))


def fmi3_package() -> Path:
    return source_package("vtol_fmi3")


def own_packages() -> dict[str, Path]:
    """Every FMU source package of this installation by name."""
    return {"vtol_fmus": wrapper_dir(), "vtol_fmi3": fmi3_package()} | {p.name: p for p in bundled_packages()}


def ssp_sources() -> Path:
    """The SSD and the scenarios' parameter sets: the clone's `ssp/`, or a wheel's `ssp_data/`."""
    clone = checkout()
    return clone / "ssp" if clone is not None else PACKAGE_DIR / "ssp_data"


def system_ssd() -> Path:
    return ssp_sources() / "SystemStructure.ssd"


def scenario_dir() -> Path:
    return ssp_sources() / "scenarios"


_COMPUTED = {
    "CHECKOUT": checkout,
    "SSP_SOURCES": ssp_sources,
    "SYSTEM_SSD": system_ssd,
    "SCENARIO_DIR": scenario_dir,
    "WRAPPER_DIR": wrapper_dir,
    "BUNDLED_PACKAGES": bundled_packages,
    "FMI3_PACKAGE": fmi3_package,
    "OWN_PACKAGES": own_packages,
}


def __getattr__(name: str) -> Any:
    """The upper-case places, computed when asked (PEP 562)."""
    if name in _COMPUTED:
        return _COMPUTED[name]()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class BuildDirs:
    """Where built FMUs (`fmus`) and packed scenario archives (`ssp`) go."""

    fmus: Path
    ssp: Path


def user_cache_root() -> Path:
    """This installation's cache folder: one per version and place of the sources, so that two
    installations never take each other's FMUs for their own."""
    from platformdirs import user_cache_dir

    key = hashlib.sha256(f"{__version__}\0{wrapper_dir()}".encode()).hexdigest()[:12]
    return Path(user_cache_dir("vtol-cosim", appauthor=False)) / key


def in_checkout(folder: Path | None = None) -> bool:
    """True if `folder` (default: the current folder) is inside the clone this package runs from."""
    clone = checkout()
    if clone is None:
        return False
    try:
        here = (folder or Path.cwd()).resolve()
    except OSError:  # the current folder was removed
        return False
    return here == clone or clone in here.parents


def default_output_root() -> Path:
    """The clone's own folder when the command runs inside it, else this installation's cache."""
    clone = checkout()
    if clone is not None and in_checkout():
        return clone
    return user_cache_root()


def build_dirs(root: Path | None = None) -> BuildDirs:
    """`root/fmus` and `root/ssp` (root: `default_output_root()` unless given)."""
    base = default_output_root() if root is None else Path(root)
    return BuildDirs(base / "fmus", base / "ssp")
