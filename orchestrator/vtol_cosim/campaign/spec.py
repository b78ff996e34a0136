"""A campaign and its flights: N seeds for every combination of the swept parameter values.

- Combinations: the cartesian product of the `--vary` lists, in the order given (the last one
  changes fastest); no `--vary` is one combination, the scenario as it is.
- Seeds: flight i (i = 0 .. N-1) of every combination flies seed_i, the top 31 bits of the first
  word of `numpy.random.SeedSequence(S).spawn(...)[i]` (which is `SeedSequence(S, spawn_key=(i,))`):
  independent streams, reproducible from S alone, the same whatever N, the worker count or the
  order flights finish in. Every combination flies the same N seeds (common random numbers): a
  sweep compares its values under the same turbulence. 31 bits because an FMI Integer is 32-bit
  signed (Wind.seed <= 2147483647).
- Identity: a flight is (scenario, seed, varied values, stop time); its run id is the first 16 hex
  digits of the SHA-256 of that tuple as canonical JSON (values by parameter name, numbers as
  Python's shortest repr), so `15.4` and `15.40` are the same flight and the order of `--vary`
  options does not matter. Settings every flight shares (`FlightSettings`: `--set`, `--step`,
  `--algorithm`, the coupling options, `--envelope`) enter the tuple when they are not the
  defaults, so the flights of a campaign without them keep their run ids.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.master.coupling_settings import CouplingSettings
from vtol_cosim.plan.checks import Override
from vtol_cosim.study.envelope import Envelope
from vtol_cosim.wording import counted

SEED_BITS = 31
RUN_ID_DIGITS = 16
MAX_FLIGHTS = 100_000  # listed in memory when a campaign starts; weeks of flying on one machine


def flight_seed(campaign_seed: int, index: int) -> int:
    """The seed of flight `index` of a campaign seeded with `campaign_seed` (0 <= seed < 2**31)."""
    word = np.random.SeedSequence(campaign_seed, spawn_key=(index,)).generate_state(1, np.uint32)[0]
    return int(word) >> (32 - SEED_BITS)


def canonical(value: str) -> str:
    """A value as it enters a run id: numbers by their shortest repr, anything else as written."""
    try:
        return repr(float(value))
    except ValueError:
        return value


def is_number(value: str) -> bool:
    try:
        float(value)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class FlightSettings:
    """What every flight of a campaign is flown with besides its seed and varied values: `--set`,
    `--step` (None: the SSD's), `--algorithm`, the coupling options and the envelope (as `run`'s)."""

    overrides: tuple[Override, ...] = ()
    step_size: float | None = None
    algorithm: str = "jacobi"
    coupling: CouplingSettings = field(default_factory=CouplingSettings)
    envelope: Envelope = field(default_factory=Envelope)

    def identity(self) -> dict[str, object]:
        """The settings that differ from the defaults, as they enter a run id (JSON values)."""
        defaults = FlightSettings()
        shown: dict[str, object] = {}
        if self.overrides:
            shown["set"] = sorted(
                [f"{o.component}.{o.parameter}", canonical(str(o.value))] for o in self.overrides
            )
        for name in ("step_size", "algorithm", "coupling", "envelope"):
            value = getattr(self, name)
            if value != getattr(defaults, name):
                shown[name] = repr(float(value)) if name == "step_size" else repr(value)
        return shown

    def spec_fields(self) -> dict[str, Any]:
        """The ScenarioSpec fields these settings give (the overrides go with the flight's own)."""
        return {
            "step_size": self.step_size,
            "algorithm": self.algorithm,
            "coupling": self.coupling,
            "envelope": self.envelope,
        }


def run_id(
    scenario: str,
    seed: int,
    values: dict[str, str],
    stop_time: float,
    settings: FlightSettings | None = None,
) -> str:
    """The stable identity of a flight (see the module docstring)."""
    record = {
        "scenario": scenario,
        "seed": int(seed),
        "values": {name: canonical(value) for name, value in sorted(values.items())},
        "stop_time": repr(float(stop_time)),
    }
    shown = {} if settings is None else settings.identity()
    if shown:
        record["settings"] = shown
    identity = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(identity.encode("utf-8")).hexdigest()[:RUN_ID_DIGITS]


@dataclass(frozen=True)
class Variation:
    """One `--vary Component.parameter=v1,v2,...`: a parameter and the values it takes."""

    component: str
    parameter: str
    values: tuple[str, ...]

    @property
    def name(self) -> str:
        return f"{self.component}.{self.parameter}"

    @property
    def numeric(self) -> bool:
        """True when every value is a number: its runs.parquet column is then float64, else string."""
        return all(is_number(v) for v in self.values)

    @classmethod
    def parse(cls, text: str) -> Variation:
        name, sep, listed = text.partition("=")
        component, dot, parameter = name.strip().partition(".")
        values = tuple(v.strip() for v in listed.split(","))
        if not sep or not dot or not component or not parameter.strip() or not all(values):
            raise ConfigurationError(f"--vary {text!r}: expected Component.parameter=v1,v2,...")
        variation = cls(component.strip(), parameter.strip(), values)
        seen: set[str] = set()
        for value in values:
            if canonical(value) in seen:
                raise ConfigurationError(f"value {value} given twice", element=f"--vary {variation.name}")
            seen.add(canonical(value))
        if variation.parameter == "seed":
            raise ConfigurationError(
                "seeds come from --seed and --runs, not from --vary", element=f"--vary {variation.name}"
            )
        return variation


@dataclass(frozen=True)
class Flight:
    """One flight of a campaign: the scenario flown with one seed and one combination of values."""

    run_id: str
    scenario: str
    seed_index: int
    seed: int
    values: tuple[tuple[str, str], ...]
    stop_time: float
    settings: FlightSettings = field(default_factory=FlightSettings)

    def overrides(self) -> tuple[Override, ...]:
        """The campaign's --set values, then this flight's varied values."""
        out = list(self.settings.overrides)
        for name, value in self.values:
            component, _, parameter = name.partition(".")
            out.append(Override(component, parameter, value))
        return tuple(out)


@dataclass(frozen=True)
class Campaign:
    """`runs` seeds (derived from `seed`) for every combination of the variations' values.

    `scenario` is what identifies the system in every run id: a scenario name, or the absolute
    path of the archive. `stop_time` is resolved (the SSD's default when --stop is not given).
    """

    scenario: str
    runs: int
    stop_time: float
    seed: int = 0
    variations: tuple[Variation, ...] = ()
    settings: FlightSettings = field(default_factory=FlightSettings)

    def __post_init__(self) -> None:
        if self.runs < 1:
            raise ConfigurationError(f"--runs {self.runs}: must be at least 1")
        if self.seed < 0:
            raise ConfigurationError(f"--seed {self.seed}: must be a non-negative integer")
        if not (math.isfinite(self.stop_time) and self.stop_time > 0):
            raise ConfigurationError(f"--stop {self.stop_time:g}: must be a positive number of seconds")
        flights = self.runs * self.combinations
        if flights > MAX_FLIGHTS:
            raise ConfigurationError(
                f"--runs {self.runs} x {self.combinations} combinations is {flights} flights, more than "
                f"{MAX_FLIGHTS} in one campaign: split it into several (each its own --out and --seed)"
            )
        names = [v.name for v in self.variations]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ConfigurationError(f"{twice[0]} is varied twice; give all its values in one --vary")
        both = sorted(set(names) & {f"{o.component}.{o.parameter}" for o in self.settings.overrides})
        if both:
            raise ConfigurationError(f"{both[0]} is both set and varied; give it once", element="--set")

    @property
    def combinations(self) -> int:
        return math.prod(len(v.values) for v in self.variations)

    def flights(self) -> list[Flight]:
        """Every flight, combination by combination, each with seeds 0 .. runs-1."""
        seeds = [flight_seed(self.seed, i) for i in range(self.runs)]
        names = [v.name for v in self.variations]
        flights = []
        for combination in itertools.product(*(v.values for v in self.variations)):
            values = tuple(zip(names, combination))
            for index, seed in enumerate(seeds):
                identity = run_id(self.scenario, seed, dict(values), self.stop_time, self.settings)
                flights.append(
                    Flight(identity, self.scenario, index, seed, values, self.stop_time, self.settings)
                )
        return flights

    def describe(self) -> str:
        varied = " x ".join(f"{len(v.values)} {v.name}" for v in self.variations)
        return (
            f"{self.scenario}: {counted(self.runs * self.combinations, 'flight')} "
            f"({counted(self.runs, 'seed')}"
            + (f" x {varied}" if varied else "")
            + f"), stop {self.stop_time:g} s, seed {self.seed}"
        )
