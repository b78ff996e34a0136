"""A campaign from start to end: resolve and check it once, fly what is missing, keep every row, plot.

The scheduling process resolves the scenario once (building FMUs or repacking the archive if
stale, which is not safe to do from several processes at once) and passes the archive's path to
the workers; it checks every `--vary` against the FMUs before any flight, so a misspelt parameter
is one line, not a campaign of failures.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc

from vtol_cosim.api import ScenarioSpec, resolve_source, seed_overrides, time_grid
from vtol_cosim.build.fmus import scenario_names
from vtol_cosim.campaign import columns
from vtol_cosim.campaign.folder import CAMPAIGN_FILE, check_same_scenario, locked_folder, previous_definition
from vtol_cosim.campaign.outcome import CRASHED, FAILED, OK, TIMEOUT
from vtol_cosim.campaign.rows import flight_row, row_schema
from vtol_cosim.campaign.runner import Backend
from vtol_cosim.campaign.spec import Campaign, FlightSettings, Variation
from vtol_cosim.campaign.store import PARTS_DIR, RUNS_FILE, RunStore
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.outputs.files import check_encodable, check_fits, refuse_link, write_atomic
from vtol_cosim.plan.checks import check_range, coerce
from vtol_cosim.plan.model_description import read_fmu_info
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system

COMPACT_EVERY = 60.0
REQUIRED_COMPONENTS = ("Plant", "Trajectory")


@dataclass(frozen=True)
class PreparedCampaign:
    """A checked campaign, the archive its flights read, its release slots and the varied units."""

    campaign: Campaign
    archive: Path
    release_slots: int
    units: dict[str, str]


@dataclass(frozen=True)
class CampaignResult:
    """What a campaign command did: its flights' rows (this campaign's only), counts and files."""

    table: pa.Table
    already_done: int
    flown: int
    counts: dict[str, int]
    wall_time: float
    files: tuple[Path, ...]


def _check_variation(system, variation: Variation) -> str:
    """The parameter's unit; a ConfigurationError naming the --vary if it cannot be set as given."""
    place = {"element": f"--vary {variation.name}"}
    component = system.component(variation.component)
    if component is None:
        known = ", ".join(c.name for c in system.components)
        raise ConfigurationError(f"no component '{variation.component}' (components: {known})", **place)
    info = read_fmu_info(component.fmu_path)
    name = component.variable_of(variation.parameter)  # a swapped-in FMU's, by its contract's name
    variable = info.variables.get(name)
    if variable is None or variable.causality != "parameter":
        raise ConfigurationError(f"{variation.component} has no parameter '{variation.parameter}'", **place)
    named = component.contract_name(variation.parameter)
    converted = named is not None and named.unit is not None  # the flight converts and checks those
    for value in () if converted else variation.values:
        try:
            outside = check_range(info, name, coerce(value, info.variable_type(variable)))
        except ValueError as error:
            raise ConfigurationError(f"bad value: {error}", **place) from None
        if outside:
            raise ConfigurationError(outside, **place)
    unit = info.unit_of(variable)
    if converted:
        return named.unit
    return "" if unit is None else unit.name


def prepare_campaign(
    source: str | Path,
    runs: int,
    *,
    seed: int = 0,
    variations: tuple[Variation, ...] = (),
    stop_time: float | None = None,
    settings: FlightSettings | None = None,
    label: str | None = None,
) -> PreparedCampaign:
    """Resolve the scenario once, check the variations, the stop time and the settings every
    flight shares (`--set`, `--step`: the rest is checked by the first flight), and fix the campaign
    (`label`: what names the system in run ids, rows and messages; default the scenario's name or
    the archive's absolute path)."""
    settings = FlightSettings() if settings is None else settings
    archive = resolve_source(source).resolve()
    if label is None:
        label = str(source) if str(source) in scenario_names() else str(archive)
    with open_system(archive) as system:
        missing = [name for name in REQUIRED_COMPONENTS if system.component(name) is None]
        if missing:
            raise ConfigurationError(
                f"not a flight: no component {', '.join(missing)} to summarise", file=str(source)
            )
        seed_overrides(system, 0)
        spec = ScenarioSpec(archive, stop_time=stop_time, step_size=settings.step_size)
        stop = time_grid(system, spec).stop
        make_plan(system, settings.overrides)  # a --set that no flight could fly: one line now
        units = {v.name: _check_variation(system, v) for v in variations}
        slots = sum(len(c.event_parameters) for c in system.components)
    campaign = Campaign(label, runs, stop, seed, tuple(variations), settings)
    return PreparedCampaign(campaign, archive, slots, units)


def _progress_bar(total: int, initial: int):
    """tqdm over flights, on a terminal only; returns (update, close)."""
    if not sys.stderr.isatty():
        return (lambda failed: None), (lambda: None)
    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, unit="flight", desc="campaign", dynamic_ncols=True)

    def update(failed: int) -> None:
        bar.set_postfix(failed=failed, refresh=False)
        bar.update(1)

    return update, bar.close


def archive_digest(archive: Path) -> str | None:
    """SHA-256 of an .ssp archive's bytes (None for a folder or an .ssd)."""
    return hashlib.sha256(archive.read_bytes()).hexdigest() if archive.is_file() else None


def _write_definition(prepared: PreparedCampaign, out_dir: Path, digest: str | None) -> None:
    campaign = prepared.campaign
    definition = {
        "scenario": campaign.scenario,
        "archive": str(prepared.archive),
        "archive_sha256": digest,
        "runs": campaign.runs,
        "seed": campaign.seed,
        "stop_time": campaign.stop_time,
        "vary": {v.name: list(v.values) for v in campaign.variations},
        "settings": campaign.settings.identity(),
        "flights": campaign.runs * campaign.combinations,
    }
    write_atomic(out_dir / CAMPAIGN_FILE, (json.dumps(definition, indent=2) + "\n").encode("utf-8"))


def run_campaign(
    prepared: PreparedCampaign,
    out_dir: Path,
    backend: Backend,
    *,
    say: Callable[[str], None] = print,
    plots: bool = True,
) -> CampaignResult:
    """Fly the campaign's missing flights on `backend`, persisting each as it finishes, then plot.

    Interrupted (KeyboardInterrupt) or not, the rows of every finished flight are in
    `out_dir/runs.parquet` when this returns or raises.
    """
    check_encodable(out_dir)
    written = [CAMPAIGN_FILE, RUNS_FILE, f"{PARTS_DIR}/{'0' * 16}.parquet", "excursion_by_release.png"]
    written += [f"excursion_vs_{variation.name}.png" for variation in prepared.campaign.variations]
    for name in written:
        check_fits(out_dir / name, "the output folder")  # before anything flies (outputs/files.py)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigurationError(f"cannot create the output folder: {error.strerror}", file=out_dir) from None
    with locked_folder(out_dir):
        return _run_locked(prepared, out_dir, backend, say, plots)


def _run_locked(
    prepared: PreparedCampaign, out_dir: Path, backend: Backend, say: Callable[[str], None], plots: bool
) -> CampaignResult:
    campaign = prepared.campaign
    refuse_link(out_dir / PARTS_DIR)
    schema = row_schema(campaign, prepared.release_slots, prepared.units)
    store = RunStore(out_dir, schema)
    held = set(pc.unique(store.table()["scenario"]).to_pylist()) if store.held else set()
    check_same_scenario(out_dir, campaign.scenario, held)
    say(campaign.describe())  # before listing the flights, which takes seconds for the largest campaigns
    flights = campaign.flights()
    by_id = {f.run_id: f for f in flights}
    done = store.done() & by_id.keys()
    todo = [f for f in flights if f.run_id not in done]
    earlier = previous_definition(out_dir)
    if store.held and store.table().num_rows and earlier.get("settings", {}) != campaign.settings.identity():
        raise ConfigurationError(
            f"holds flights flown with other settings ({earlier.get('settings') or 'the defaults'}, not "
            f"{campaign.settings.identity() or 'the defaults'}): use another --out",
            file=out_dir,
        )
    digest, previous = archive_digest(prepared.archive), earlier.get("archive_sha256")
    _write_definition(prepared, out_dir, digest)
    if done:
        say(f"{len(done)} of {len(flights)} flights already done")
        if previous is not None and previous != digest:
            say(
                f"warning: {prepared.archive} changed since the last command in {out_dir}: the done "
                "flights flew the earlier archive; use another --out to keep them apart"
            )
    if todo:
        say(f"flying {len(todo)} on {backend.description}")
    sort_keys = [v.name for v in campaign.variations] + ["seed_index", "run_id"]
    counts = {OK: 0, FAILED: 0, CRASHED: 0, TIMEOUT: 0}
    update, close_bar = _progress_bar(len(flights), len(done))
    started = last_compaction = time.perf_counter()
    try:
        with closing(backend.outcomes(todo, prepared.archive)) as outcomes:
            for outcome in outcomes:
                store.add(flight_row(by_id[outcome.run_id], outcome, schema, prepared.release_slots))
                counts[outcome.status] += 1
                update(counts[FAILED] + counts[CRASHED])
                if time.perf_counter() - last_compaction > COMPACT_EVERY:
                    store.compact(sort_keys)
                    last_compaction = time.perf_counter()
    finally:
        close_bar()
        store.compact(sort_keys)
    wall = time.perf_counter() - started
    table = store.table()
    table = table.filter(pc.is_in(table["run_id"], value_set=columns.array(list(by_id), pa.string())))
    table = table.sort_by([(key, "ascending") for key in sort_keys])
    files: tuple[Path, ...] = ()
    if plots:
        from vtol_cosim.campaign.plots import campaign_plots

        files = tuple(campaign_plots(table.to_pylist(), prepared, out_dir))
    return CampaignResult(table, len(done), sum(counts.values()), counts, wall, files)
