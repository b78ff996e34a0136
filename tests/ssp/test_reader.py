"""The SSP reader: archives, folders and .ssd files; bindings from .ssv and inline; refusals."""

from __future__ import annotations

import os
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, gain, integrator, write_system
from vtol_cosim.errors import ConfigurationError, ValidationError
from vtol_cosim.master.execution import Execution, TimeGrid
from vtol_cosim.outputs.recorders import MemorySink
from vtol_cosim.plan.checks import Override
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import LinearTransformation, open_system

SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="start">
  <ssv:Parameters>
    <ssv:Parameter name="{prefix}x0"><ssv:Real value="{value}" unit="{unit}"/></ssv:Parameter>
  </ssv:Parameters>
  <ssv:Units><ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/></ssc:Unit></ssv:Units>
</ssv:ParameterSet>
"""


def final_x(folder: Path, overrides: tuple[Override, ...] = ()) -> float:
    """x at t = 1 s of an integrator fed u = 1 by a gain with k = 0 and offset 1: x0 + 1 exactly."""
    with open_system(folder) as system:
        sink = MemorySink()
        Execution(make_plan(system, overrides), TimeGrid(0.0, 1.0, 0.1), "jacobi", [sink]).run()
        return float(sink.result()["I.x"][-1])


def feed(**integrator_parameters) -> tuple[list, list]:
    return (
        [gain(k=0.0), integrator(**integrator_parameters)],
        [Link("I.x", "G.u"), Link("G.y", "I.u", factor=1.0, offset=1.0)],
    )


def test_reads_connections_units_and_the_default_experiment(tmp_path, toy_fmu_dir):  # noqa: F811
    toys, links = feed(x0=2.0)
    folder = write_system(tmp_path, toys, links, stop=3.0, step=0.05, fmu_dir=toy_fmu_dir)
    with open_system(folder) as system:
        assert [c.name for c in system.components] == ["G", "I"]
        assert system.connections[1].transformation == LinearTransformation(1.0, 1.0)
        assert system.connections[0].transformation is None
        assert system.default_experiment.stop_time == 3.0 and system.default_experiment.step_size == 0.05
        assert system.component("I").connector("x").unit == "m"
        assert system.component("I").parameter_bindings[0].values[0].value == 2.0


def test_inline_binding_sets_the_parameter(tmp_path, toy_fmu_dir):  # noqa: F811
    toys, links = feed(x0=2.0)
    assert final_x(write_system(tmp_path, toys, links, fmu_dir=toy_fmu_dir)) == pytest.approx(3.0, abs=1e-12)


@pytest.mark.parametrize("value, unit, expected", [(2.5, "m", 3.5), (0.002, "km", 3.0)])
def test_ssv_file_binding_with_unit_conversion(tmp_path, toy_fmu_dir, value, unit, expected):  # noqa: F811
    """x0 from a .ssv file; 0.002 km arrives as 2 m."""
    (tmp_path / "start.ssv").write_text(SSV.format(prefix="", value=value, unit=unit))
    toys, links = feed()
    toys[1] = replace(toys[1], ssv="start.ssv")
    assert final_x(write_system(tmp_path, toys, links, fmu_dir=toy_fmu_dir)) == pytest.approx(
        expected, abs=1e-12
    )


def test_override_wins_over_the_binding(tmp_path, toy_fmu_dir):  # noqa: F811
    toys, links = feed(x0=2.0)
    folder = write_system(tmp_path, toys, links, fmu_dir=toy_fmu_dir)
    assert final_x(folder, (Override.parse("I.x0=-4"),)) == pytest.approx(-3.0, abs=1e-12)


def test_unbound_parameters_keep_the_fmu_default(tmp_path, toy_fmu_dir):  # noqa: F811
    """Integrator.x0 defaults to 0 in its modelDescription; nothing is copied into the master."""
    toys, links = feed()
    assert final_x(write_system(tmp_path, toys, links, fmu_dir=toy_fmu_dir)) == pytest.approx(1.0, abs=1e-12)


def test_archive_is_read_and_its_folder_removed(tmp_path, toy_fmu_dir):  # noqa: F811
    toys, links = feed(x0=2.0)
    folder = write_system(tmp_path / "unpacked", toys, links, fmu_dir=toy_fmu_dir)
    archive = tmp_path / "toy.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        for f in folder.iterdir():
            zf.write(f, f.name)
    with open_system(archive) as system:
        extracted = system.ssd_path.parent
        assert extracted.is_dir() and extracted != folder
    assert not extracted.exists()
    assert final_x(archive) == pytest.approx(3.0, abs=1e-12)


def test_a_kept_archive_is_unpacked_once_until_it_changes(tmp_path, toy_fmu_dir):  # noqa: F811
    """keep=KeptArchive(): the next open with it of the same unchanged archive reads the same folder;
    a rewritten archive (or another) is unpacked anew and the old folder removed, and closing it
    removes the last."""
    from vtol_cosim.ssp.reader import KeptArchive

    folder = write_system(tmp_path / "unpacked", *feed(x0=2.0), fmu_dir=toy_fmu_dir)
    archive = tmp_path / "toy.ssp"

    def pack(stamp: int) -> None:
        with zipfile.ZipFile(archive, "w") as zf:
            for f in folder.iterdir():
                zf.write(f, f.name)
        os.utime(archive, ns=(stamp, stamp))  # each packing a modification time of its own

    pack(2_000_000_000)
    keep = KeptArchive()
    with open_system(archive, keep=keep) as system:
        first = system.ssd_path.parent
    with open_system(archive, keep=keep) as system:
        assert system.ssd_path.parent == first and first.is_dir()
    with open_system(archive) as system:  # not keeping: a folder of its own, removed
        assert system.ssd_path.parent != first
    pack(3_000_000_000)
    with open_system(archive, keep=keep) as system:
        second = system.ssd_path.parent
        assert second != first
    assert not first.exists()
    keep.close()
    assert not second.exists()


def test_bad_parameter_values_are_all_reported(tmp_path, toy_fmu_dir):  # noqa: F811
    toys, links = feed(x0=2.0, nonsense=1.0)
    folder = write_system(tmp_path, toys, links, fmu_dir=toy_fmu_dir)
    with open_system(folder) as system, pytest.raises(ValidationError) as error:
        make_plan(system, (Override.parse("G.k=abc"), Override.parse("Nobody.k=1")))
    messages = [str(p) for p in error.value.problems]
    assert not any("'nonsense'" in m for m in messages)  # SSP 1.0: ignored, with a warning
    assert any("--set G.k" in m and "bad value" in m for m in messages)
    assert any("unknown component 'Nobody'" in m for m in messages)


@pytest.mark.parametrize(
    "text, message",
    [
        ('<!DOCTYPE x [<!ENTITY a "aaaa">]><x>&a;</x>', "DTD"),
        ("<ssd:SystemStructureDescription", "malformed XML"),
    ],
)
def test_hostile_or_broken_xml_is_refused(tmp_path, text, message):
    (tmp_path / "SystemStructure.ssd").write_text(text)
    with pytest.raises(ConfigurationError, match=message) as error, open_system(tmp_path):
        pass
    assert "SystemStructure.ssd" in str(error.value)


def test_archive_entries_outside_the_folder_are_refused(tmp_path):
    archive = tmp_path / "evil.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("../outside.txt", "x")
        zf.writestr("SystemStructure.ssd", "<x/>")
    with pytest.raises(ConfigurationError, match="outside the extraction folder"), open_system(archive):
        pass
    assert not (tmp_path.parent / "outside.txt").exists()


def test_a_file_that_is_not_a_zip_is_refused(tmp_path):
    (tmp_path / "broken.ssp").write_bytes(b"PK\x03\x04 not really")
    with (
        pytest.raises(ConfigurationError, match="not a valid SSP archive"),
        open_system(tmp_path / "broken.ssp"),
    ):
        pass


def test_result_values_are_exact_for_the_bound_system(tmp_path, toy_fmu_dir):  # noqa: F811
    """The recorded x rises by exactly h per step from x0 (u = 1): bindings, routing and time together."""
    toys, links = feed(x0=2.0)
    folder = write_system(tmp_path, toys, links, fmu_dir=toy_fmu_dir)
    with open_system(folder) as system:
        sink = MemorySink()
        Execution(make_plan(system), TimeGrid(0.0, 1.0, 0.1), "gauss-seidel", [sink]).run()
    result = sink.result()
    assert np.allclose(result["I.x"], 2.0 + result.time, rtol=0, atol=1e-12)
