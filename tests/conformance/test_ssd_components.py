"""A component whose source is another SSD (`type="application/x-ssp-definition"`), SSP 1.0 §5.2.3:
"handled as if the top-level system of the SSD/SSP was present in the enclosing system instead of
the component with one special case: Any parameter bindings in the component are treated as if they
were present in the top-level system of the SSP/SSD after all parameter bindings of the system.
Therefore they take priority over any of the existing parameter bindings"."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
from vtol_cosim.errors import ConfigurationError

from .ssp10 import (
    NS,
    bindings,
    component,
    connection,
    exit_codes,
    final,
    inline,
    parameters,
    ssv_file,
    system,
    write,
)

IN = (
    '<ssd:Connectors><ssd:Connector name="in" kind="input"><ssc:Real unit="m"/></ssd:Connector>'
    "</ssd:Connectors>"
)


def ssd(root: str) -> str:
    """A whole SSD file around the system `root`."""
    return (
        f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {NS} version="1.0" '
        f'name="inner">{root}</ssd:SystemStructureDescription>'
    )


INNER = ssd(
    system(
        "Inner", component("G", "Gain"), connection("in", "G.u"), before=IN + bindings(inline({"G.k": 2.0}))
    )
)


def reference(inner: str = "", source: str = "inner.ssd", kind: str = "application/x-ssp-definition") -> str:
    """Component C: the SSD `source`, with its connector `in` and `inner` (bindings)."""
    return f'<ssd:Component name="C" source="{source}" type="{kind}">{IN}{inner}</ssd:Component>'


def folder_for(tmp_path: Path, toy_fmu_dir: Path, root: str, inner: str = INNER) -> Path:
    return write(tmp_path, root, toy_fmu_dir, files={"inner.ssd": inner})


def test_the_ssd_stands_in_for_the_component(tmp_path, toy_fmu_dir):
    """I.x = 3 m (x0 = 3, u unconnected) -> C.in -> C.G.u: C.G.y = k u = 2 x 3, the inner system's
    FMUs by hierarchical names under the component's."""
    root = system(
        "root",
        component("I", "Integrator") + reference(),
        connection("I.x", "C.in"),
        before=bindings(inline({"I.x0": 3.0})),
    )
    folder = folder_for(tmp_path, toy_fmu_dir, root)
    assert parameters(folder) == {"C.G.k": 2.0, "I.x0": 3.0}
    assert final(folder, "C.G.y") == 6.0
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_the_components_bindings_come_after_the_systems(tmp_path, toy_fmu_dir):
    root = system("root", reference(bindings(inline({"G.k": 3.0}))))
    assert parameters(folder_for(tmp_path, toy_fmu_dir, root)) == {"C.G.k": 3.0}


def test_the_enclosing_systems_bindings_win(tmp_path, toy_fmu_dir):
    root = system("root", reference(bindings(inline({"G.k": 3.0}))), before=bindings(inline({"C.G.k": 5.0})))
    assert parameters(folder_for(tmp_path, toy_fmu_dir, root)) == {"C.G.k": 5.0}


def test_an_ssp_component_stands_in_as_its_ssd(tmp_path, toy_fmu_dir):
    """type application/x-ssp-package: the archive's SystemStructure.ssd, its FMU inside the archive."""
    packed = tmp_path / "packed"
    packed.mkdir()
    (packed / "SystemStructure.ssd").write_text(
        INNER.replace('source="Gain.fmu"', 'source="resources/G.fmu"')
    )
    (packed / "resources").mkdir()
    (packed / "resources" / "G.fmu").write_bytes((toy_fmu_dir / "Gain.fmu").read_bytes())
    archive = shutil.make_archive(str(tmp_path / "inner"), "zip", packed)
    root = system("root", reference(bindings(inline({"G.k": 3.0})), "inner.ssp", "application/x-ssp-package"))
    folder = write(tmp_path / "system", root, toy_fmu_dir)
    shutil.copy(archive, folder / "inner.ssp")
    assert parameters(folder) == {"C.G.k": 3.0}
    assert exit_codes(folder, tmp_path / "out") == (0, 0)
    assert not [
        p for p in Path(tempfile.gettempdir()).glob("vtol_ssp_*") if (p / "resources" / "G.fmu").exists()
    ]


def test_another_component_type_is_refused_by_name(tmp_path, toy_fmu_dir):
    root = system("root", reference(source="inner.cdf", kind="application/x-cdf"))
    folder = folder_for(tmp_path, toy_fmu_dir, root)
    with pytest.raises(ConfigurationError, match="component type 'application/x-cdf' is not supported"):
        parameters(folder)
    assert exit_codes(folder, tmp_path / "out") == (2, 2)


@pytest.mark.parametrize(
    "inner, refusal",
    [
        (ssd(system("Inner", reference(), before=IN)), "SSD 'inner.ssd' contains itself"),
        (ssd(system("Inner", component("G", "Gain"))), "inner.ssd has no connector 'in'"),
    ],
    ids=["itself", "a connector it lacks"],
)
def test_an_ssd_component_that_cannot_stand_in_is_refused_by_name(tmp_path, toy_fmu_dir, inner, refusal):
    folder = folder_for(tmp_path, toy_fmu_dir, system("root", reference()), inner)
    with pytest.raises(ConfigurationError, match=refusal):
        parameters(folder)
    assert exit_codes(folder, tmp_path / "out") == (2, 2)


def test_the_referenced_ssd_is_checked_against_the_schema(tmp_path, toy_fmu_dir, capsys):
    """validate and run check it as they check the SSD (here: ssd:Connectors after ssd:Elements)."""
    broken = INNER.replace(IN, "").replace("</ssd:Elements>", "</ssd:Elements>" + IN)
    folder = folder_for(tmp_path, toy_fmu_dir, system("root", reference()), broken)
    assert exit_codes(folder, tmp_path / "out") == (2, 2)
    assert "inner.ssd: line 1: ssd:System 'Inner'" in capsys.readouterr().out


def test_source_base_component_resolves_against_the_referenced_ssd(tmp_path, toy_fmu_dir):
    """§5.2.3 sourceBase: "if the attribute is specified as component the URI is resolved against the
    (resolved) URI of the component source": sub/values.ssv beside sub/inner.ssd."""
    binding = '<ssd:ParameterBinding source="values.ssv" sourceBase="component"/>'
    root = system("root", reference(bindings(binding), source="sub/inner.ssd"))
    inner = INNER.replace('source="Gain.fmu"', 'source="../Gain.fmu"')
    files = {"sub/inner.ssd": inner, "sub/values.ssv": ssv_file({"G.k": 4.0})}
    folder = write(tmp_path, root, toy_fmu_dir, files=files)
    assert parameters(folder) == {"C.G.k": 4.0}
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def _levels(depth: int, fan_out: int) -> dict[str, str]:
    """L1.ssd ... L{depth}.ssd: each level `fan_out` references to the next, the last one Gain."""
    files = {}
    for level in range(1, depth + 1):
        if level == depth:
            elements = component("G", "Gain")
        else:
            elements = "".join(
                f'<ssd:Component name="R{k}" source="L{level + 1}.ssd" type="application/x-ssp-definition"/>'
                for k in range(fan_out)
            )
        files[f"L{level}.ssd"] = ssd(system(f"L{level}", elements))
    return files


def test_each_referenced_ssd_is_read_once_and_the_flattened_system_is_bounded(tmp_path, toy_fmu_dir, capsys):
    """Ten references a level multiply: three levels are 100 components, read at once; six would be
    10^5, refused in one line (MAX_COMPONENTS) once the bound is passed, not flattened whole."""
    from vtol_cosim.cli import main
    from vtol_cosim.ssp.reader import MAX_COMPONENTS, open_system

    small = write(
        tmp_path / "small",
        system("Root", '<ssd:Component name="T" source="L1.ssd" type="application/x-ssp-definition"/>'),
        toy_fmu_dir,
        files=_levels(3, 10),
    )
    with open_system(small) as read:
        assert (
            len(read.components) == 100 and len(set(read.definition_files)) == len(read.definition_files) == 3
        )
    big = write(
        tmp_path / "big",
        system("Root", '<ssd:Component name="T" source="L1.ssd" type="application/x-ssp-definition"/>'),
        toy_fmu_dir,
        files=_levels(6, 10),
    )
    with pytest.raises(ConfigurationError, match=f"more than {MAX_COMPONENTS} components"):
        with open_system(big):
            pass
    assert main(["validate", str(big)]) == 2 and "more than" in capsys.readouterr().err
