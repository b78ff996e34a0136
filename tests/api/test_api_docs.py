"""docs/api.md's example runs as printed (the scenario's archive the session's), and the public names
are the documented ones, importable from `vtol_cosim` itself."""

from __future__ import annotations

import re
from pathlib import Path

import vtol_cosim

DOC = (Path(__file__).resolve().parents[2] / "docs" / "api.md").read_text()


def test_the_example_runs_as_printed(scenario_archive, capsys, monkeypatch, tmp_path):
    example = re.search(r"```python\n(.*?)```", DOC, re.S).group(1)
    assert '"staggered"' in example
    monkeypatch.chdir(tmp_path)
    exec(example.replace('"staggered"', repr(str(scenario_archive("staggered")))), {})  # noqa: S102
    out = capsys.readouterr().out
    assert re.match(r"302 points, altitude at 3 s: -?\d+\.\d{4} m\n302 points in ", out), out


def test_the_public_names_are_exported_and_documented():
    assert set(vtol_cosim.__all__) >= {"run", "Simulation", "Result", "SimulationState", "ConfigurationError"}
    assert set(vtol_cosim.__all__) == {"__version__", *vtol_cosim._HOMES}
    for name in vtol_cosim.__all__:
        assert getattr(vtol_cosim, name) is not None
    for name in ("run", "Simulation", "Result", "ExecutionReport", "CouplingSettings"):
        assert f"`{name}" in DOC or f"vtol_cosim.{name}" in DOC, name
        assert getattr(vtol_cosim, name).__doc__
