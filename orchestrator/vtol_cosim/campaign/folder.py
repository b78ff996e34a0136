"""A campaign's output folder: one writer at a time, one scenario per folder.

Two commands writing one folder at once would each keep their own rows in memory and the last
to compact runs.parquet would drop the other's; so a command holds an exclusive `fcntl` lock on
DIR/.campaign.lock while it writes (released by the system when the process ends, however it
ends: no stale lock to clear by hand). A folder holding a campaign of another scenario (as
campaign.json or runs.parquet say) is refused: its rows would mix with the new ones.
"""

from __future__ import annotations

import json
from pathlib import Path

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.outputs import files

LOCK_FILE = ".campaign.lock"
CAMPAIGN_FILE = "campaign.json"


def locked_folder(out_dir: Path):
    """Hold the folder's lock while the block runs; a ConfigurationError if another command has it."""
    return files.locked_folder(out_dir, LOCK_FILE, "campaign command")


def previous_definition(out_dir: Path) -> dict:
    """What campaign.json of an earlier command says ({} if there is none or it is unreadable)."""
    try:
        definition = json.loads((out_dir / CAMPAIGN_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return definition if isinstance(definition, dict) else {}


def check_same_scenario(out_dir: Path, scenario: str, scenarios_in_rows: set[str]) -> None:
    """A ConfigurationError if the folder holds a campaign of another scenario."""
    earlier = previous_definition(out_dir).get("scenario")
    others = sorted(s for s in scenarios_in_rows | ({earlier} if earlier else set()) if s != scenario)
    if others:
        raise ConfigurationError(
            f"holds a campaign of {others[0]!r}, not of {scenario!r}: use another --out", file=out_dir
        )
