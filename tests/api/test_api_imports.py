"""The package's imports: no cycles, and the general master imports neither pythonfmu (nor our FMUs'
packages) nor matplotlib for a system that needs neither; `import vtol_cosim` stays light."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest
import scipy.sparse
from scipy.sparse.csgraph import connected_components

PACKAGE = Path(__file__).resolve().parents[2] / "orchestrator" / "vtol_cosim"
GENERAL = ("ssp", "plan", "master", "outputs")  # the general SSP master's packages


def _package(module: str) -> str:
    """`master` for vtol_cosim.master.execution, "" for vtol_cosim itself."""
    return module.split(".")[1] if "." in module else ""


FOREIGN = ("pythonfmu", "pythonfmu3", "vtol_fmi", "vtol_fmi3", "vtol_fmus", "vtol_physics", "matplotlib")


def _modules() -> dict[str, Path]:
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = ("vtol_cosim", *path.relative_to(PACKAGE).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def _imports(path: Path, modules: dict[str, Path], deferred: bool) -> set[str]:
    """The package's modules `path` imports: at its top level (outside `if TYPE_CHECKING:`), and
    with `deferred` inside its functions too."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) and not deferred:
                continue
            if isinstance(child, ast.ImportFrom) and child.module and not child.level:
                for alias in child.names:
                    name = f"{child.module}.{alias.name}"
                    found.add(name if name in modules else child.module)
            elif isinstance(child, ast.Import):
                found.update(alias.name for alias in child.names)
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    return {name for name in found if name in modules}


def _python(code: str) -> str:
    """What `code` prints in a fresh interpreter of this environment."""
    command = [sys.executable, "-c", code]
    return subprocess.run(command, capture_output=True, text=True, timeout=120, check=True).stdout


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The groups of modules that import each other in a circle (strongly connected, more than one)."""
    names = sorted(graph)
    index = {name: k for k, name in enumerate(names)}
    rows = [index[a] for a in names for b in graph[a] if b != a]
    columns = [index[b] for a in names for b in graph[a] if b != a]
    matrix = scipy.sparse.coo_array(([1] * len(rows), (rows, columns)), shape=(len(names), len(names)))
    _, labels = connected_components(matrix.tocsr(), directed=True, connection="strong")
    groups: dict[int, list[str]] = {}
    for name, label in zip(names, labels):
        groups.setdefault(int(label), []).append(name)
    return [group for group in groups.values() if len(group) > 1]


def test_the_package_imports_no_module_in_a_circle():
    modules = _modules()
    graph = {name: _imports(path, modules, deferred=False) for name, path in modules.items()}
    assert _cycles(graph) == []


def test_the_general_master_imports_no_module_in_a_circle_even_inside_functions():
    modules = _modules()
    general = {
        name: path
        for name, path in modules.items()
        if _package(name) in GENERAL or name in ("vtol_cosim.api", "vtol_cosim.errors")
    }
    graph = {name: _imports(path, modules, deferred=True) & general.keys() for name, path in general.items()}
    assert _cycles(graph) == []
    assert "vtol_cosim.master.registry" in graph and "vtol_cosim.master.time_grid" in graph


def test_a_system_of_c_fmus_runs_without_pythonfmu_or_matplotlib(ring, tmp_path):
    code = (
        "import json, sys, vtol_cosim\n"
        f"result = vtol_cosim.run({str(ring)!r}, stop=0.5, out={str(tmp_path / 'out')!r})\n"
        "print(json.dumps([len(result.time), sorted(sys.modules)]))\n"
    )
    points, loaded = json.loads(_python(code))
    assert points == 51 and (tmp_path / "out" / "results.csv").is_file()
    assert [m for m in loaded if m.split(".")[0] in FOREIGN] == []


def test_importing_the_package_imports_nothing_heavy():
    loaded = set(json.loads(_python("import json, sys, vtol_cosim\nprint(json.dumps(sorted(sys.modules)))")))
    assert "vtol_cosim" in loaded
    assert not loaded & {"numpy", "fmpy", "pandas", "vtol_cosim.api", "vtol_cosim.master.execution"}


@pytest.mark.parametrize("runs", [(2,), (2, 3)], ids=["new folder", "resumed"])
def test_a_campaign_without_plots_never_imports_matplotlib_or_pandas(tmp_path, runs):
    """The summary a campaign prints (its excursions per release) reads the rows as dicts, and its
    rows are written and read back without pyarrow's pandas conversion (campaign/columns.py): in
    a new folder, and in one that holds rows already."""
    out = tmp_path / "campaign"
    for count in runs:
        code = (
            "import json, sys\n"
            "from vtol_cosim.cli import main\n"
            f"sys.argv = ['vtol-cosim', 'campaign', 'simultaneous', '--runs', '{count}', '--workers', '1',\n"
            f"            '--stop', '0.05', '--no-plots', '--out', {str(out)!r}]\n"
            "code = main()\n"
            "print(json.dumps([code, 'matplotlib' in sys.modules, 'pandas' in sys.modules]))\n"
        )
        *lines, last = _python(code).splitlines()
        assert json.loads(last) == [0, False, False]
    flown = "flew 1 flight in" if len(runs) > 1 else "flew 2 flights in"  # the last command's
    assert any(line.startswith(flown) for line in lines), lines
    assert (out / "runs.parquet").is_file()
