"""The state runs share beyond one run is owned by a `Session` passed explicitly (session.py): two
sessions in one process share none of it, closing one frees what it holds (its kept FMU instances,
the folders its FMUs and archive are unpacked in, its plot process) and leaves the other's alone,
and the package keeps no such state in module globals."""

from __future__ import annotations

import ast
import zipfile
from dataclasses import replace
from pathlib import Path

import pytest
import vtol_cosim
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import write_decay
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.master.slave import Slave
from vtol_cosim.session import Session
from vtol_cosim.ssp.archive import UnpackedFmus

PACKAGE = Path(vtol_cosim.__file__).parent


@pytest.fixture
def decay(tmp_path, toy_fmu_dir) -> Path:  # noqa: F811
    """x' = -x over 1 s in steps of 0.1 s, two pythonfmu FMUs (Gain, Integrator) in an SSD folder."""
    return write_decay(tmp_path / "decay", toy_fmu_dir)


@pytest.fixture
def made(monkeypatch) -> list[Slave]:
    """Every slave instantiated, in order."""
    slaves: list[Slave] = []
    original = Slave.instantiate

    def counted(self: Slave) -> None:
        slaves.append(self)
        original(self)

    monkeypatch.setattr(Slave, "instantiate", counted)
    return slaves


def _keeping(source: Path) -> ScenarioSpec:
    return ScenarioSpec(source, keep_instances=True)


def test_two_sessions_keep_their_own_instances_and_folders(decay, made):
    """Each session keeps the instances of its run; the next run of a session resets its own (no
    new instance), never the other's; closing one frees its instances and removes its folders."""
    with Session() as first, Session() as second:
        x_first = run_scenario(_keeping(decay), session=first).result["I.x"]
        assert len(made) == 2 and second.kept.kept is None
        run_scenario(_keeping(decay), session=second)
        assert len(made) == 4  # the second session took nothing of the first's
        kept_first, kept_second = first.kept.kept, second.kept.kept
        assert kept_first is not None and kept_second is not None
        assert {id(s) for s in kept_first.slaves}.isdisjoint(id(s) for s in kept_second.slaves)
        folders_first, folders_second = first.folders.folders, second.folders.folders
        assert len(folders_first) == len(folders_second) == 2  # Gain's and Integrator's, each its own
        assert set(folders_first).isdisjoint(folders_second)
        assert all(f.is_dir() for f in folders_first + folders_second)

        again = run_scenario(_keeping(decay), session=first).result["I.x"]
        assert len(made) == 4  # reset and flown again in the first session's kept instances
        assert again.tobytes() == x_first.tobytes()

        kept_slaves = first.kept.kept.slaves
        first.close()
        assert first.kept.kept is None and first.folders.folders == []
        assert not any(f.exists() for f in folders_first)  # its folders are gone
        assert all(slave._fmu is None for slave in kept_slaves)  # its instances freed
        assert all(f.is_dir() for f in folders_second)  # the other session's untouched
        run_scenario(_keeping(decay), session=second)
        assert len(made) == 4  # the second session still has its instances
    assert not any(f.exists() for f in folders_second)


def test_a_run_without_a_session_leaves_nothing_behind(decay, made, monkeypatch):
    """`run` and `run_scenario` without `session=` run in a fresh one, closed at the end: a run that
    asks to keep its instances frees them all the same, and its folders go."""
    acquired: list[Path] = []
    original = UnpackedFmus.acquire

    def recorded(self: UnpackedFmus, fmu: Path) -> tuple[Path, tuple]:
        folder, key = original(self, fmu)
        acquired.append(folder)
        return folder, key

    monkeypatch.setattr(UnpackedFmus, "acquire", recorded)
    run_scenario(_keeping(decay))
    vtol_cosim.run(decay)
    assert len(acquired) == 4 and not any(f.exists() for f in acquired)
    assert all(slave._fmu is None for slave in made)


def test_a_simulation_unpacks_into_its_session(decay):
    """A Simulation given a session unpacks its FMUs there while it lives; without one, into its own
    session, whose folders go with it."""
    with Session() as session:
        with vtol_cosim.Simulation(decay, session=session) as sim:
            sim.initialize()
            folders = session.folders.folders
            assert len(folders) == 2 and all(f.is_dir() for f in folders)
        assert session.folders.folders == [] and not any(f.exists() for f in folders)
    with vtol_cosim.Simulation(decay) as sim:
        sim.initialize()
        own = [Path(slave._fmu.unzipDirectory) for slave in sim._execution.slaves]
        assert all(f.is_dir() for f in own)
    assert not any(f.exists() for f in own)


def test_the_kept_archive_is_the_sessions(decay, tmp_path, made):
    """A keeping run of an .ssp leaves it unpacked in its session for the next (not unpacked again),
    never in another session; the session's close removes it."""
    archive = tmp_path / "decay.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        for f in decay.rglob("*"):
            zf.write(f, f.relative_to(decay).as_posix())
    with Session() as first, Session() as second:
        run_scenario(_keeping(archive), session=first)
        unpacked = first.archive.folder
        assert unpacked is not None and unpacked.is_dir() and second.archive.folder is None
        run_scenario(replace(_keeping(archive), stop_time=0.5), session=first)
        assert first.archive.folder == unpacked
        run_scenario(_keeping(archive), session=second)
        assert second.archive.folder not in (None, unpacked)
        first.close()
        assert not unpacked.exists() and second.archive.folder.is_dir()


def test_each_session_has_its_own_plot_process():
    """Plotting starts a session's own plot process; a session that never plots starts none, and
    closing one session ends its process only."""
    with Session() as quiet:
        pass
    assert "plots" not in quiet._parts  # never asked for: nothing started
    with Session() as first, Session() as second:
        a, b = first.plots.start(), second.plots.start()
        assert a is not b and a.alive and b.alive
        assert first.plots.start() is a  # reused by the session's later flights
        first.close()
        assert not a.alive and b.alive
    assert not b.alive


# -- no process-wide state in module globals ------------------------------------------------------
MUTABLE_CALLS = {"dict", "list", "set", "defaultdict", "deque", "OrderedDict", "Counter"}
SYNC_CALLS = {"Lock", "RLock", "Event", "Condition", "Semaphore"}  # what guards shared state
# What stays process-wide, each for a reason of the process itself, not of a run:
ALLOWED = {
    # the Python modules pythonfmu FMUs loaded into this interpreter: sys.modules is the process's,
    # so two sessions would otherwise silently run each other's module of one name
    ("plan/fmu_contents.py", "_loaded"),
    # every private temporary folder alive, removed as the process exits (also at once, os._exit)
    ("ssp/archive.py", "_live_folders"),
    ("ssp/archive.py", "atexit"),
    # the signals the command line's handlers received: signal dispositions are the process's
    ("cli_interrupts.py", "_pending"),
    ("cli_interrupts.py", "_acknowledged"),
}


def _called(node: ast.expr) -> str | None:
    if isinstance(node, ast.Call):
        function = node.func
        return function.attr if isinstance(function, ast.Attribute) else getattr(function, "id", None)
    return None


MUTATORS = {"append", "extend", "insert", "add", "update", "setdefault", "pop", "popitem", "clear"}
MUTATORS |= {"remove", "discard", "appendleft", "popleft"}


def _mutated(tree: ast.Module) -> set[str]:
    """Names a function body changes in place: `name.append(...)`, `name[k] = ...`, `del name[k]`."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in MUTATORS:
            if isinstance(node.func.value, ast.Name):
                names.add(node.func.value.id)
        targets = node.targets if isinstance(node, (ast.Assign, ast.Delete)) else []
        if isinstance(node, (ast.AugAssign, ast.AnnAssign)):
            targets = [node.target]
        names |= {
            t.value.id for t in targets if isinstance(t, ast.Subscript) and isinstance(t.value, ast.Name)
        }
    return names


def module_state(source: str) -> set[str]:
    """The names a module keeps state in: module-level locks, module-level mutable containers but
    the constant tables (UPPER_CASE, never changed in place), every name rebound by `global`, and
    "atexit" for a handler registered at import."""
    tree = ast.parse(source)
    mutated = _mutated(tree)
    found: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.Expr) and _called(node.value) == "register":
            found.add("atexit")
        targets, value = [], None
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets, value = [node.target], node.value
        if value is None:
            continue
        lock = _called(value) in SYNC_CALLS
        mutable = isinstance(value, (ast.Dict, ast.List, ast.Set, ast.DictComp, ast.ListComp, ast.SetComp))
        mutable = mutable or _called(value) in MUTABLE_CALLS
        for name in (t.id for t in targets if isinstance(t, ast.Name) and t.id != "__all__"):
            constant = name.isupper() and name not in mutated
            if lock or (mutable and not constant):
                found.add(name)
    for node in ast.walk(tree):
        if isinstance(node, ast.Global):
            found |= set(node.names)
    return found


def test_the_check_finds_module_state():
    """The check itself: what it must find, and constants it must leave alone."""
    source = """
import atexit
import threading
from collections import defaultdict
_cache: dict[str, int] = {}
_seen = set()
_by_name = defaultdict(list)
_lock = threading.Lock()
_current = None
CONSTANT = (1, 2)
NAMES = frozenset({"a"})
TABLE = {"a": 1}
POOL = []
REGISTRY = {}
__all__ = ["f"]

def f():
    global _current
    _current = 1
    POOL.append(TABLE["a"])
    REGISTRY["b"] = 2

atexit.register(f)
"""
    found = {"_cache", "_seen", "_by_name", "_lock", "_current", "POOL", "REGISTRY", "atexit"}
    assert module_state(source) == found


def test_no_module_keeps_process_wide_state_but_the_listed():
    """Every module of the package: no module-level mutable container, lock or `global`-rebound
    name, but the few that are the process's by nature (ALLOWED, each with its reason)."""
    found = {
        (path.relative_to(PACKAGE).as_posix(), name)
        for path in sorted(PACKAGE.rglob("*.py"))
        for name in module_state(path.read_text(encoding="utf-8"))
    }
    assert found - ALLOWED == set()
    assert ALLOWED - found == set()  # an entry no longer needed goes from the list


def test_the_documented_session_example_runs(scenario_archive, tmp_path, monkeypatch):
    """docs/api.md's Session example, shortened to 0.5 s: three flights in one session, each its
    own folder with its plots (drawn by the one plot process of the session)."""
    doc = (PACKAGE.parents[1] / "docs" / "api.md").read_text(encoding="utf-8")
    example = doc.split("## `vtol_cosim.Session()`")[1].split("```python\n")[1].split("```")[0]
    assert '"calm"' in example and "stop=10.0" in example
    monkeypatch.chdir(tmp_path)
    code = example.replace('"calm"', repr(str(scenario_archive("calm")))).replace("stop=10.0", "stop=0.5")
    exec(code, {"vtol_cosim": vtol_cosim})  # noqa: S102
    flown = [tmp_path / f"w{wind}" for wind in (5, 10, 15)]
    assert all((folder / "altitude.png").is_file() for folder in flown)
    csvs = [(folder / "results.csv").read_bytes() for folder in flown]
    assert len(set(csvs)) == 3  # the wind differs, so does the flight
