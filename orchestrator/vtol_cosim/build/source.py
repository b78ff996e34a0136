"""Where a run or a check reads its system from: a scenario name or a path (kept apart from api.py so
that `validate` finds its archive without importing the master)."""

from __future__ import annotations

import os
import stat
from pathlib import Path

from vtol_cosim.build.fmus import ensure_scenario, scenario_names
from vtol_cosim.errors import ConfigurationError


def resolve_source(source: str | Path) -> Path:
    """A scenario name becomes its (fresh) archive; anything else must be an existing path."""
    text = str(source)
    if text in scenario_names():
        return ensure_scenario(text)
    path = Path(source)
    try:
        mode = path.stat().st_mode
    except (OSError, ValueError):
        mode = None
    if mode is not None and not (stat.S_ISDIR(mode) or stat.S_ISREG(mode)):
        raise ConfigurationError("neither a file nor a folder (a device, FIFO or socket)", file=text)
    if mode is not None:
        return path
    where = "" if path.is_absolute() else f" (relative: looked up from the current folder {os.getcwd()})"
    raise ConfigurationError(
        f"unknown scenario, and no such file or folder{where}; scenarios: {', '.join(scenario_names())}",
        file=text,
    )
