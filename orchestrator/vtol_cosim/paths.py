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
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from vtol_cosim import __version__

PACKAGE_DIR = Path(__file__).resolve().parent
SCHEMA_DIR = PACKAGE_DIR / "ssp" / "schemas"


def _find_checkout() -> Path | None:
    """The clone this package runs from (an editable install), or None (installed from a wheel)."""
    root = PACKAGE_DIR.parents[1]
    markers = (root / "pyproject.toml", root / "ssp" / "SystemStructure.ssd", root / "sources" / "vtol_fmus")
    return root if all(marker.exists() for marker in markers) else None


def _package_dir(name: str) -> Path:
    """The folder of one of the FMU source packages of this installation (not found on the import
    path: see the module docstring)."""
    folder = (CHECKOUT / "sources" / name) if CHECKOUT is not None else PACKAGE_DIR.parent / name
    if not (folder / "__init__.py").is_file():
        raise RuntimeError(f"package {name} is not installed with vtol-cosim (looked for {folder})")
    return folder


CHECKOUT = _find_checkout()
SSP_SOURCES = CHECKOUT / "ssp" if CHECKOUT is not None else PACKAGE_DIR / "ssp_data"
SYSTEM_SSD = SSP_SOURCES / "SystemStructure.ssd"
SCENARIO_DIR = SSP_SOURCES / "scenarios"
WRAPPER_DIR = _package_dir("vtol_fmus")
BUNDLED_PACKAGES = (_package_dir("vtol_physics"), _package_dir("vtol_fmi"))
FMI3_PACKAGE = _package_dir("vtol_fmi3")


@dataclass(frozen=True)
class BuildDirs:
    """Where built FMUs (`fmus`) and packed scenario archives (`ssp`) go."""

    fmus: Path
    ssp: Path


def user_cache_root() -> Path:
    """This installation's cache folder: one per version and place of the sources, so that two
    installations never take each other's FMUs for their own."""
    from platformdirs import user_cache_dir

    key = hashlib.sha256(f"{__version__}\0{WRAPPER_DIR}".encode()).hexdigest()[:12]
    return Path(user_cache_dir("vtol-cosim", appauthor=False)) / key


def in_checkout(folder: Path | None = None) -> bool:
    """True if `folder` (default: the current folder) is inside the clone this package runs from."""
    if CHECKOUT is None:
        return False
    try:
        here = (folder or Path.cwd()).resolve()
    except OSError:  # the current folder was removed
        return False
    return here == CHECKOUT or CHECKOUT in here.parents


def default_output_root() -> Path:
    """The clone's own folder when the command runs inside it, else this installation's cache."""
    if CHECKOUT is not None and in_checkout():
        return CHECKOUT
    return user_cache_root()


def build_dirs(root: Path | None = None) -> BuildDirs:
    """`root/fmus` and `root/ssp` (root: `default_output_root()` unless given)."""
    base = default_output_root() if root is None else Path(root)
    return BuildDirs(base / "fmus", base / "ssp")
