"""The kit's report: the contract check, then each behavioural test's measured value and bound.

`run_kit(replacement)` checks the FMU against its role's contract (the SSD's wired connectors,
the parameters our scenarios bind), and only if it fits flies the role's benches (`BENCHES` of
kit/<role>.py), each giving `Check`s: what was measured, against which bound, from which
independent reference. A bench that cannot fly (a value it sets that the FMU lacks, an FMU
error) is one failure naming why; the other benches still fly.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

from vtol_cosim.components.contract import contracts, our_fmus
from vtol_cosim.components.swap import Replacement, contract_problems
from vtol_cosim.errors import ConfigurationError, VtolCosimError
from vtol_cosim.kit.harness import Candidate
from vtol_cosim.plan.model_description import read_fmu_info


@dataclass(frozen=True)
class Check:
    """One behavioural test: `measured` must satisfy `relation` `bound` (`<=`, or `>=`)."""

    name: str
    measured: float
    bound: float
    unit: str
    reference: str
    relation: str = "<="
    note: str = ""

    @property
    def passed(self) -> bool:
        if not math.isfinite(self.measured):
            return False
        return self.measured <= self.bound if self.relation == "<=" else self.measured >= self.bound

    def to_json(self) -> dict:
        return {**asdict(self), "passed": self.passed}


@dataclass
class Report:
    """The contract problems and the checks of one FMU in one role."""

    role: str
    fmu: str
    fmi_version: str = ""
    contract: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    checks: list[Check] = field(default_factory=list)
    failed_to_fly: list[str] = field(default_factory=list)
    wall_time: float = 0.0

    @property
    def passed(self) -> bool:
        return not self.contract and not self.failed_to_fly and all(c.passed for c in self.checks)

    def text(self) -> str:
        lines = [f"{self.fmu} as {self.role} (FMI {self.fmi_version or '?'})"]
        count = len(self.contract)
        lines.append("contract: " + ("ok" if not count else f"{count} mismatch{'es' if count > 1 else ''}"))
        lines += [f"  mismatch: {m}" for m in self.contract]
        lines += [f"  note: {w}" for w in self.warnings]
        for check in self.checks:
            mark = "pass" if check.passed else "FAIL"
            lines.append(
                f"{mark}  {check.name}: {check.measured:.6g} {check.unit} (bound {check.relation} "
                f"{check.bound:.6g}; {check.reference})" + (f" [{check.note}]" if check.note else "")
            )
        lines += [f"FAIL  {f}" for f in self.failed_to_fly]
        passed = sum(c.passed for c in self.checks)
        total = len(self.checks) + len(self.failed_to_fly)
        verdict = "PASSED" if self.passed else "FAILED"
        lines.append(f"{verdict}: {passed} of {total} tests passed in {self.wall_time:.1f} s")
        return "\n".join(lines)

    def to_json(self) -> dict:
        return {
            "role": self.role,
            "fmu": self.fmu,
            "fmi_version": self.fmi_version,
            "passed": self.passed,
            "contract": self.contract,
            "warnings": self.warnings,
            "checks": [c.to_json() for c in self.checks],
            "failed_to_fly": self.failed_to_fly,
            "wall_time": self.wall_time,
        }


Bench = Callable[[Candidate, dict], list[Check]]


def benches(role: str) -> tuple[Bench, ...]:
    """The role's benches, in order (`BENCHES` of kit/plant.py, kit/payload_release.py, ...)."""
    import importlib

    module = re.sub(r"(?<!^)(?=[A-Z])", "_", role).lower()
    return importlib.import_module(f"vtol_cosim.kit.{module}").BENCHES


def _fly_bench(index: int, candidate: Candidate, ours: dict) -> list[Check] | str:
    """In the benches' process: the checks of the role's bench `index` (by number: a bench may be
    a closure, which does not pickle), or why it could not fly (the error's line)."""
    try:
        return benches(candidate.role)[index](candidate, ours)
    except VtolCosimError as error:
        return str(error)


def _fly_benches(report: Report, candidate: Candidate, ours: dict) -> None:
    """Fly the role's benches in a child process (campaign/host.py, as campaign flights fly): an
    FMU that ends the process (`_exit(0)`, `abort()`, a crash) ends the child, and its bench is a
    failure saying so rather than a missing verdict with our exit code 0. A bench that cannot fly
    is one failure; the others still report (a new child after one ended)."""
    from vtol_cosim.campaign.host import FlightHost, HostDied, HostError

    host = FlightHost()
    try:
        for index, bench in enumerate(benches(candidate.role)):
            title = bench.__name__.replace("_", " ")
            try:
                flown = host.call(_fly_bench, index, candidate, ours)
            except HostDied as died:
                how = str(died).removeprefix("the flight process died ")  # "(exit code 0)"
                report.failed_to_fly.append(f"{title}: no verdict: the FMU ended the process {how}")
                continue
            except HostError as error:
                report.failed_to_fly.append(f"{title}: did not fly: {error}")
                continue
            if isinstance(flown, str):
                report.failed_to_fly.append(f"{title}: did not fly: {flown}")
            else:
                report.checks += flown
    finally:
        host.close()


def run_kit(replacement: Replacement) -> Report:
    """Check `replacement.fmu` against its role's contract, then fly the role's tests."""
    from vtol_cosim.paths import system_ssd
    from vtol_cosim.ssp.reader import read_ssd

    started = time.perf_counter()
    report = Report(replacement.component, str(replacement.fmu))
    info = read_fmu_info(replacement.fmu)  # a ConfigurationError names what is wrong with the file
    report.fmi_version = info.fmi_version
    ours = our_fmus()
    all_contracts = contracts(ours)
    if replacement.component not in all_contracts:
        raise ConfigurationError(
            f"no component {replacement.component!r} (components: {', '.join(all_contracts)})", element="--as"
        )
    contract = all_contracts[replacement.component]
    system = read_ssd(system_ssd())
    names = [p.name for p in contract.parameters]
    report.contract = [p.message for p in contract_problems(system, replacement, info, names)]
    for parameter in contract.parameters:
        if parameter.bound_by and replacement.fmu_name(parameter.name) not in info.variables:
            report.warnings.append(
                f"no parameter {replacement.fmu_name(parameter.name)}: scenario "
                f"{', '.join(parameter.bound_by)} binds it, so it cannot fly with this FMU"
            )
    if not report.contract:
        _fly_benches(report, Candidate(replacement, contract), ours)
    report.wall_time = time.perf_counter() - started
    return report
