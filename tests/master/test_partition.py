"""How a two-process run shares the components: the SSD's step-cost hints, the exhaustive split,
longest-processing-time-first beyond it, and the fallback guess without hints."""

from __future__ import annotations

import itertools

import pytest
from vtol_cosim.master.parallel import partition
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system


@pytest.fixture(scope="module")
def plan(scenario_archive):
    with open_system(scenario_archive("simultaneous")) as system:
        yield make_plan(system)


def test_the_study_s_system_goes_to_the_split_measured_fastest(plan):
    """docs/performance.md: worker Controller, Wind, Trajectory beat every other split tried
    (1.55 s against 1.93 s for the guess without hints)."""
    assert [c.step_cost for c in plan.system.components] == [8.0, 7.0, 19.0, 14.0, 31.0]
    share = partition.worker_share(plan)
    assert sorted(plan.components[k].name for k in share) == ["Controller", "Trajectory", "Wind"]


def test_the_exhaustive_split_is_the_best_of_all():
    costs = [31.0, 19.0, 14.0, 8.0, 7.0, 3.0]
    overhead = partition.MAIN_OVERHEAD_US
    best = partition._best_split(costs)

    def slowest(worker):
        on_worker = sum(costs[k] for k in worker)
        return max(overhead + sum(costs) - on_worker, on_worker)

    every = [w for r in range(1, len(costs)) for w in itertools.combinations(range(len(costs)), r)]
    assert slowest(best) == min(map(slowest, every))


def test_longest_first_balances_many_components_within_the_largest_cost():
    """Graham's bound for two machines: LPT's slower side exceeds the ideal by at most the
    largest job; here equal jobs, so the sides differ by at most one job."""
    costs = [5.0] * 20
    worker = partition._longest_first(costs)
    on_worker = sum(costs[k] for k in worker)
    on_main = partition.MAIN_OVERHEAD_US + sum(costs) - on_worker
    assert abs(on_main - on_worker) <= 5.0


def test_without_hints_the_guess_counts_the_values_moved(plan):
    """8 us for the doStep plus 1 us per value: Trajectory moves its 8 outputs and no inputs."""
    from dataclasses import replace

    bare = replace(
        plan,
        system=replace(
            plan.system, components=tuple(replace(c, step_cost=None) for c in plan.system.components)
        ),
    )
    k = [c.name for c in plan.components].index("Trajectory")
    assert partition.estimated_cost(bare, k) == 8.0 + 8
    assert partition.estimated_cost(plan, k) == 8.0


@pytest.mark.parametrize(("free", "expected"), [(1.9, 2), (1.5, 2), (1.4, 1), (-6.0, 1)])
def test_auto_takes_two_processes_only_while_the_cpus_are_free(monkeypatch, free, expected):
    """On a machine already busy, two processes waiting on each other every step are several times
    slower than one: `auto` then keeps one (explicit `2` is still obeyed)."""
    monkeypatch.setattr(partition, "parallel_supported", lambda: True)
    cpus_free = partition.FreeCpus(busy=lambda: partition._cpus() - free)  # the load injected
    assert partition.resolve_processes("auto", "jacobi", 30_000, cpus_free) == expected
    assert partition.resolve_processes("auto", "jacobi", 100, cpus_free) == 1
    assert partition.resolve_processes("auto", "gauss-seidel", 30_000, cpus_free) == 1


def test_the_free_cpus_are_sampled_once_per_run_and_anew_for_the_next(monkeypatch):
    busy = iter([0.1, 9.0])
    monkeypatch.setattr(partition, "load_average", lambda: next(busy))
    run = partition.FreeCpus()
    assert run() == run() == partition._cpus() - 0.1  # the early worker and the run agree
    assert partition.FreeCpus()() == partition._cpus() - 9.0  # a notebook's next run measures anew


def test_elsewhere_than_x86_64_two_processes_are_refused_and_auto_keeps_one(monkeypatch):
    """The shared block's memory-ordering argument holds on x86-64 only (master/parallel/jacobi.py):
    on an ARM machine `2` is refused in one line and `auto` runs Jacobi in this process."""
    from vtol_cosim.errors import ConfigurationError
    from vtol_cosim.master.algorithms import Jacobi
    from vtol_cosim.master.registry import make_algorithm

    monkeypatch.setattr(partition.platform, "machine", lambda: "aarch64")
    monkeypatch.setattr(partition, "load_average", lambda: 0.0)
    assert not partition.parallel_supported()
    with pytest.raises(
        ConfigurationError, match=r"^processes: 2 processes need an x86-64 machine, not aarch64$"
    ):
        make_algorithm("jacobi", 30_000, processes=2)
    assert type(make_algorithm("jacobi", 30_000, processes="auto")) is Jacobi
