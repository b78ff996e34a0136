"""Jacobi and Gauss-Seidel on toy FMUs against closed-form solutions of the coupled recurrences.

The loop: Integrator x' = u (exact for u held over a step) and a sampled Gain y = k x, connected
x -> Gain.u and y -> Integrator.u. With zero-order hold the co-simulation is a linear recurrence
we can solve exactly, so the master must reproduce it to rounding (tolerance 1e-12 relative).
"""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

import numpy as np
import pytest
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, Toy, gain, integrator, write_system
from vtol_cosim.errors import ValidationError
from vtol_cosim.master.algorithms import gauss_seidel_order
from vtol_cosim.master.execution import Execution, TimeGrid
from vtol_cosim.outputs.recorders import MemorySink
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import Component, Connection, System, open_system

ROOT = Path(__file__).resolve().parents[2]
K, X0, H, STOP = -2.0, 1.5, 0.1, 2.0
LOOP = [Link("I.x", "G.u"), Link("G.y", "I.u")]


def run(folder: Path, algorithm: str, step: float = H, stop: float = STOP):
    with open_system(folder) as system:
        sink = MemorySink()
        Execution(make_plan(system), TimeGrid(0.0, stop, step), algorithm, [sink]).run()
        return sink.result()


@pytest.fixture(scope="module")
def loop(tmp_path_factory, toy_fmu_dir) -> Path:  # noqa: F811
    return write_system(
        tmp_path_factory.mktemp("loop"), [gain(k=K), integrator(x0=X0)], LOOP, fmu_dir=toy_fmu_dir
    )


def jacobi_closed_form(n: np.ndarray, h: float) -> np.ndarray:
    """x_{n+1} = x_n + h k x_{n-1} (the gain lags one step), x_0 = x0, x_1 = x0 (1 + h k).

    Roots of l^2 - l - h k = 0; x_n = a l1^n + b l2^n fitted to x_0, x_1.
    """
    l1, l2 = (1 + math.sqrt(1 + 4 * h * K)) / 2, (1 - math.sqrt(1 + 4 * h * K)) / 2
    x1 = X0 * (1 + h * K)
    b = (x1 - l1 * X0) / (l2 - l1)
    return (X0 - b) * l1**n + b * l2**n


def test_jacobi_matches_the_closed_form_recurrence(loop):
    result = run(loop, "jacobi")
    n = np.round(result.time / H)
    assert np.allclose(result["I.x"], jacobi_closed_form(n, H), rtol=1e-12, atol=1e-14)
    # the gain's output is k times the integrator's previous point
    assert np.allclose(result["G.y"][1:], K * result["I.x"][:-1], rtol=1e-12)


def test_gauss_seidel_is_forward_euler_of_the_loop(loop):
    """Gain first (declaration order), then the integrator with the fresh y = k x_n: x_n = x0 (1 + h k)^n."""
    result = run(loop, "gauss-seidel")
    n = np.round(result.time / H)
    assert np.allclose(result["I.x"], X0 * (1 + H * K) ** n, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_both_converge_to_the_continuous_solution_at_first_order(loop, algorithm):
    """Error at t = 2 s against x0 exp(k t) halves with h (observed order 1 within 0.15)."""
    errors = [
        abs(run(loop, algorithm, step=h)["I.x"][-1] - X0 * math.exp(K * STOP)) for h in (0.02, 0.01, 0.005)
    ]
    orders = [math.log2(a / b) for a, b in itertools.pairwise(errors)]
    assert all(abs(order - 1.0) < 0.15 for order in orders), orders


def test_jacobi_and_gauss_seidel_differ_by_order_h(loop):
    """Both are first order, so they agree to O(h): max difference / h stays bounded (< 1.5 x0 |k|)."""
    for h in (0.02, 0.01):
        difference = np.max(
            np.abs(run(loop, "jacobi", step=h)["I.x"] - run(loop, "gauss-seidel", step=h)["I.x"])
        )
        assert difference / h < 1.5 * X0 * abs(K)


def test_linear_transformation_on_a_connection(tmp_path, toy_fmu_dir):  # noqa: F811
    """u = f y + o: GS gives x_{n+1} = x_n + h (f k x_n + o), an affine recurrence solved in closed form."""
    f, o = 0.5, 0.3
    folder = write_system(
        tmp_path,
        [gain(k=K), integrator(x0=X0)],
        [Link("I.x", "G.u"), Link("G.y", "I.u", factor=f, offset=o)],
        fmu_dir=toy_fmu_dir,
    )
    result = run(folder, "gauss-seidel")
    n = np.round(result.time / H)
    a = 1 + H * f * K
    fixed_point = -o / (f * K)
    assert np.allclose(result["I.x"], fixed_point + (X0 - fixed_point) * a**n, rtol=1e-12)


def test_unit_conversion_from_kilometres_keeps_the_physics(tmp_path, toy_fmu_dir):  # noqa: F811
    """An integrator reporting x in km feeds the gain's input in m: the master converts (factor 1000),
    so the loop in SI is exactly the one in metres."""
    km = Toy("I", "KilometreIntegrator", (("u", "input", "m/s"), ("x", "output", "km")), {"x0": X0})
    units = '    <ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/></ssc:Unit>\n'
    folder = write_system(tmp_path, [gain(k=K), km], LOOP, units=units, fmu_dir=toy_fmu_dir)
    result = run(folder, "gauss-seidel")
    n = np.round(result.time / H)
    assert np.allclose(result["I.x"] * 1000.0, X0 * (1 + H * K) ** n, rtol=1e-12)


def test_suppressed_unit_conversion_passes_the_number_as_it_is(tmp_path, toy_fmu_dir):  # noqa: F811
    """With suppressUnitConversion the gain sees the kilometre number as metres: x' = (k/1000) x per step."""
    km = Toy("I", "KilometreIntegrator", (("u", "input", "m/s"), ("x", "output", "km")), {"x0": X0})
    units = '    <ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/></ssc:Unit>\n'
    folder = write_system(
        tmp_path,
        [gain(k=K), km],
        [Link("I.x", "G.u", suppress=True), Link("G.y", "I.u")],
        units=units,
        fmu_dir=toy_fmu_dir,
    )
    result = run(folder, "gauss-seidel")
    n = np.round(result.time / H)
    assert np.allclose(result["I.x"], X0 / 1000.0 * (1 + H * K / 1000.0) ** n, rtol=1e-12)


def test_incompatible_units_are_refused_with_the_connection_named(tmp_path, toy_fmu_dir):  # noqa: F811
    folder = write_system(
        tmp_path, [integrator("A", x0=1.0), integrator("B")], [Link("A.x", "B.u")], fmu_dir=toy_fmu_dir
    )
    with open_system(folder) as system, pytest.raises(ValidationError) as error:
        make_plan(system)
    assert "A.x -> B.u" in str(error.value) and "cannot convert" in str(error.value)


def _system(names: list[str], edges: list[tuple[str, str]]) -> System:
    return System(
        "g",
        Path("g.ssd"),
        tuple(Component(n, "", Path()) for n in names),
        tuple(Connection(a, "y", b, "u") for a, b in edges),
    )


def test_gauss_seidel_order_is_topological_with_loops_in_declaration_order():
    """The VTOL graph: sources (Trajectory, PayloadRelease) first, the Controller-Wind-Plant loop in
    SSD order; a chain declared backwards is still ordered upstream first."""
    vtol = _system(
        ["Plant", "Wind", "Controller", "Trajectory", "PayloadRelease"],
        [
            ("Trajectory", "Controller"),
            ("Plant", "Controller"),
            ("Controller", "Plant"),
            ("PayloadRelease", "Plant"),
            ("Plant", "Wind"),
            ("Wind", "Plant"),
        ],
    )
    names = [vtol.components[k].name for k in gauss_seidel_order(vtol)]
    assert names == ["Trajectory", "PayloadRelease", "Plant", "Wind", "Controller"]
    chain = _system(["C", "B", "A"], [("A", "B"), ("B", "C")])
    assert [chain.components[k].name for k in gauss_seidel_order(chain)] == ["A", "B", "C"]


def _reference_order(n: int, edges: set[tuple[int, int]]) -> list[int]:
    """The module docstring's order computed the slow, obvious way: groups from reachability both
    ways; repeatedly the group that nothing left points into, the one with the smallest member first."""
    reach = [[v == w or (v, w) in edges for w in range(n)] for v in range(n)]
    for m in range(n):  # Warshall's transitive closure
        for v in range(n):
            for w in range(n):
                reach[v][w] = reach[v][w] or (reach[v][m] and reach[m][w])
    groups = {tuple(w for w in range(n) if reach[v][w] and reach[w][v]) for v in range(n)}
    order: list[int] = []
    while groups:
        left = {v for g in groups for v in g}
        sources = [g for g in groups if not any((v, w) in edges for v in left - set(g) for w in g)]
        first = min(sources)
        order.extend(first)
        groups.remove(first)
    return order


def test_gauss_seidel_order_of_the_ssd_and_of_random_cyclic_graphs():
    """The SSD's own graph gives the order the hand-written Tarjan gave; random graphs with cycles
    (seeded) the order of an independent, obvious implementation."""
    with open_system(ROOT / "ssp" / "SystemStructure.ssd") as system:
        names = [system.components[k].name for k in gauss_seidel_order(system)]
    assert names == ["Trajectory", "PayloadRelease", "Controller", "Wind", "Plant"]
    rng = np.random.default_rng(15)
    for _ in range(200):
        n = int(rng.integers(1, 9))
        edges = {(int(a), int(b)) for a, b in rng.integers(0, n, (int(rng.integers(0, 2 * n)), 2)) if a != b}
        graph = _system([f"C{k}" for k in range(n)], [(f"C{a}", f"C{b}") for a, b in sorted(edges)])
        assert gauss_seidel_order(graph) == _reference_order(n, edges), sorted(edges)


def test_one_registry_names_the_algorithms_for_the_execution_and_the_command_line(tmp_path, capsys):
    """The command line offers exactly the registry's names, with their summaries; a name the
    registry lacks is refused in one line (exit 2) there and by make_algorithm."""
    from vtol_cosim.cli import main
    from vtol_cosim.errors import ConfigurationError
    from vtol_cosim.master.registry import ALGORITHMS, make_algorithm

    assert tuple(ALGORITHMS) == ("jacobi", "gauss-seidel", "adaptive")
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    for name, registered in ALGORITHMS.items():
        assert f"{name} ({registered.summary})" in help_text
        assert make_algorithm(name, 20).name == name
    with pytest.raises(SystemExit) as exit_code:
        main(["run", "calm", "--out", str(tmp_path), "--algorithm", "newton"])
    assert exit_code.value.code == 2
    assert re.search(r"\(choose from '?jacobi'?, '?gauss-seidel'?, '?adaptive'?\)", capsys.readouterr().err)
    with pytest.raises(
        ConfigurationError,
        match=r"^algorithm: unknown algorithm 'newton' \(jacobi or gauss-seidel or adaptive\)$",
    ):
        make_algorithm("newton", 10)
