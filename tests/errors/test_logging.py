"""Regression: every FMU instance's log messages reach its own slave, also after others are freed.

The bug fixed in slave.py: fmpy's logger proxy kept one process-wide logger pointer, so every
instance's messages went to the last-registered slave (a failing component's error explained by
another's log), and once that slave was freed, the next message crashed the process. Two Faulty
toys that log one message per step, naming their instance, show that each slave keeps its own.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
from corpus.cases import NS
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)
from corpus.toy_faulty import RAISE
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.errors import StepFailure
from vtol_cosim.master.routing import SignalBuffers
from vtol_cosim.master.slave import Slave
from vtol_cosim.plan.checks import Override
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system

H = 0.1


def _component(name: str) -> str:
    return (
        f'<ssd:Component name="{name}" source="Faulty.fmu"><ssd:Connectors>'
        '<ssd:Connector name="y" kind="output"><ssc:Real unit="s"/></ssd:Connector>'
        "</ssd:Connectors></ssd:Component>"
    )


TWO_TALKERS = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="talkers">
  <ssd:System name="talkers"><ssd:Elements>{_component("A")}{_component("B")}</ssd:Elements></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.5"/>
</ssd:SystemStructureDescription>
"""
TALK = (Override("A", "talk", 1), Override("B", "talk", 1))


@pytest.fixture()
def talkers(workspace):  # noqa: F811
    return workspace.system(TWO_TALKERS, name="talkers")


def own_messages(slave: Slave) -> list[str]:
    return [m for m in slave.messages if "steps from" in m]


def test_two_components_that_log_each_get_their_own_messages(talkers):
    with open_system(talkers) as system:
        plan = make_plan(system, TALK)
    buffers = SignalBuffers(plan)
    slaves = [Slave(component, k, buffers) for k, component in enumerate(plan.components)]
    a, b = slaves
    try:
        for slave in slaves:
            slave.instantiate()
            slave.set_parameters()
            slave.setup_experiment(0.0, 1.0)
            slave.enter_initialization_mode(0.0)
            slave.exit_initialization_mode(0.0)
        for n in range(3):
            for slave in slaves:
                slave.do_step(n * H, H)
        for slave, name in ((a, "A"), (b, "B")):
            assert own_messages(slave) == [f"[ok] {name} steps from t = {n * H:.6g} s" for n in range(3)]
        b.close()  # B registered last: with one process-wide logger, A's next message would reach freed B
        a.do_step(3 * H, H)
        assert own_messages(a)[-1] == "[ok] A steps from t = 0.3 s"
    finally:
        for slave in slaves:
            slave.close()


def test_the_error_of_a_component_is_explained_by_its_own_message(talkers):
    """A (registered first) fails while B talks: the error carries A's own log message."""
    spec = ScenarioSpec(
        talkers, overrides=(*TALK, Override("A", "mode", RAISE), Override("A", "t_fail", 0.2))
    )
    with pytest.raises(StepFailure) as error:
        run_scenario(spec)
    assert error.value.component == "A" and "A broke down on purpose" in str(error.value)


def test_runs_after_freed_instances_do_not_crash(talkers):
    """In a fresh process (a crash must not take pytest with it): three runs with logging FMUs, one
    after another, each after the previous run freed its instances; the last one fails in B."""
    code = textwrap.dedent(
        f"""
        from vtol_cosim.api import ScenarioSpec, run_scenario
        from vtol_cosim.errors import StepFailure
        from vtol_cosim.plan.checks import Override
        talk = (Override("A", "talk", 1), Override("B", "talk", 1))
        for _ in range(2):
            print(run_scenario(ScenarioSpec({str(talkers)!r}, overrides=talk)).report.communication_points)
        try:
            failing = (*talk, Override("B", "mode", 1), Override("B", "t_fail", 0.2))
            run_scenario(ScenarioSpec({str(talkers)!r}, overrides=failing))
        except StepFailure as error:
            print(error)
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    first, second, failure = done.stdout.strip().splitlines()
    assert first == second == "51"  # t = 0, 0.01, ..., 0.5 (the default step)
    assert failure.startswith("B: fmi2DoStep at t = 0.2 s") and failure.endswith("B broke down on purpose")
