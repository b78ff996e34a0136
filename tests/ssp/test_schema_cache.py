"""The compiled-schema cache: a cached schema finds exactly the violations a freshly built one finds,
is used only while its schema files, xmlschema and Python are the same, and only if it is ours."""

from __future__ import annotations

import os
import pickle
import shutil
from pathlib import Path

import pytest
import xmlschema
from lxml import etree
from vtol_cosim.ssp import schema_cache
from vtol_cosim.ssp.schema import SSD_SCHEMA, SSP_SCHEMAS

SSD = Path(__file__).resolve().parents[2] / "ssp" / "SystemStructure.ssd"


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setattr(schema_cache, "cache_dir", lambda: folder)
    return folder


def violations(schema, text: str) -> list[tuple[int | None, str]]:
    tree = etree.ElementTree(etree.fromstring(text.encode()))
    return [(e.sourceline, str(e.reason)) for e in schema.iter_errors(tree)]


def broken_ssd() -> str:
    text = SSD.read_text(encoding="utf-8")
    text = text.replace('kind="input"', 'kind="sideways"', 1).replace('kind="output"', "", 1)
    return text.replace("<ssd:Connections>", "<ssd:Connections><ssd:Bogus/>", 1)


def test_a_cached_schema_finds_what_a_fresh_one_finds(cache, monkeypatch):
    xsd = SSP_SCHEMAS / SSD_SCHEMA
    fresh = xmlschema.XMLSchema11(str(xsd))
    first = schema_cache.compiled_schema(xsd)
    assert len(list(cache.glob("*.pickle"))) == 1

    def no_build(*args, **kwargs):
        raise AssertionError("built again although the cache holds it")

    monkeypatch.setattr(xmlschema.XMLSchema11, "__init__", no_build)
    cached = schema_cache.compiled_schema(xsd)
    assert cached is not first  # loaded from the file, not this process's object
    expected = violations(fresh, broken_ssd())
    assert len(expected) >= 3
    assert violations(cached, broken_ssd()) == expected
    assert violations(cached, SSD.read_text(encoding="utf-8")) == []


def test_a_changed_schema_file_is_a_new_build(cache, tmp_path):
    copy = tmp_path / "ssp-1.0"
    shutil.copytree(SSP_SCHEMAS, copy)
    xsd = copy / SSD_SCHEMA
    schema_cache.compiled_schema(xsd)
    key = schema_cache.schema_key(xsd, "XMLSchema11", xmlschema.__version__)
    common = copy / "SystemStructureCommon.xsd"  # imported, not the entry file: it counts too
    common.write_text(common.read_text() + "<!-- changed -->\n")
    assert schema_cache.schema_key(xsd, "XMLSchema11", xmlschema.__version__) != key
    text = xsd.read_text().replace('<xs:enumeration value="input"/>', '<xs:enumeration value="in"/>', 1)
    xsd.write_text(text)
    changed = schema_cache.compiled_schema(xsd)
    assert len(list(cache.glob("*.pickle"))) == 2
    assert violations(changed, SSD.read_text(encoding="utf-8"))  # kind="input" is no longer allowed
    assert schema_cache.schema_key(xsd, "XMLSchema11", "0.0.0") != schema_cache.schema_key(
        xsd, "XMLSchema11", xmlschema.__version__
    )


@pytest.mark.parametrize("damage", ["not a pickle", "another schema's build", "a pickle of no schema"])
def test_a_damaged_or_foreign_cache_file_is_rebuilt_and_finds_the_violations(cache, damage):
    """Whatever is in the cache file under the SSD schema's name, the schema used finds what a fresh
    build finds in a broken SSD (a pickle of the SSV schema would find other violations), and the
    file then holds that schema again."""
    xsd = SSP_SCHEMAS / SSD_SCHEMA
    expected = violations(xmlschema.XMLSchema11(str(xsd)), broken_ssd())
    schema_cache.compiled_schema(xsd)
    (path,) = cache.glob("*.pickle")
    other = xmlschema.XMLSchema11(str(SSP_SCHEMAS / "SystemStructureParameterValues.xsd"))
    assert violations(other, broken_ssd()) != expected  # the foreign schema would give another verdict
    contents = {
        "not a pickle": b"not a pickle",
        "another schema's build": pickle.dumps(other),
        "a pickle of no schema": pickle.dumps({"name": xsd.name}),
    }
    path.write_bytes(contents[damage])
    assert violations(schema_cache.compiled_schema(xsd), broken_ssd()) == expected
    with path.open("rb") as file:
        assert violations(pickle.load(file), broken_ssd()) == expected  # written again, as built


@pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX file modes")
def test_a_cache_file_others_can_write_is_not_loaded(cache, tmp_path):
    xsd = SSP_SCHEMAS / SSD_SCHEMA
    schema_cache.compiled_schema(xsd)
    (path,) = cache.glob("*.pickle")
    path.chmod(0o666)
    assert schema_cache._load(path, xmlschema.XMLSchema11) is None
    path.chmod(0o600)
    assert schema_cache._load(path, xmlschema.XMLSchema11) is not None
    os.symlink(path, tmp_path / "link.pickle")
    assert schema_cache._load(tmp_path / "link.pickle", xmlschema.XMLSchema11) is None


def test_an_unwritable_cache_only_costs_the_build(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setattr(schema_cache, "cache_dir", lambda: blocker / "cache")  # cannot be created
    schema = schema_cache.compiled_schema(SSP_SCHEMAS / SSD_SCHEMA)
    assert violations(schema, broken_ssd())
    assert not list(tmp_path.rglob("*.pickle")) and not list(tmp_path.rglob(".tmp-*"))


def test_a_verdict_is_what_validating_again_finds(cache, tmp_path, monkeypatch):
    from vtol_cosim.ssp import schema

    bad = tmp_path / "bad.ssd"
    bad.write_text(broken_ssd(), encoding="utf-8")
    schema._ssp_violations.cache_clear()
    first = schema.ssd_errors(bad)
    assert len(first) >= 3 and len(list((cache / "verdicts").glob("*.json"))) == 1

    def no_validator(*schema):
        raise AssertionError("validated again although the cache holds the verdict")

    monkeypatch.setattr(schema, "_schema", no_validator)
    schema._ssp_violations.cache_clear()
    assert schema.ssd_errors(bad) == first
    bad.write_text(broken_ssd().replace('kind="sideways"', 'kind="upwards"'), encoding="utf-8")
    schema._ssp_violations.cache_clear()
    with pytest.raises(AssertionError, match="validated again"):  # other bytes: validated, not recalled
        schema.ssd_errors(bad)


def test_verdicts_are_bounded_and_only_ours_are_read(cache, monkeypatch):
    monkeypatch.setattr(schema_cache, "MAX_VERDICTS", 3)
    for k in range(5):
        schema_cache.store_verdict(f"key{k}", ((k, "reason"),))
        os.utime(cache / "verdicts" / f"key{k}.json", (k, k))  # the write order, whatever the clock
    assert sorted(p.stem for p in (cache / "verdicts").glob("*.json")) == ["key2", "key3", "key4"]
    assert schema_cache.cached_verdict("key4") == ((4, "reason"),)
    if hasattr(os, "getuid"):
        (cache / "verdicts" / "key4.json").chmod(0o666)
        assert schema_cache.cached_verdict("key4") is None
    assert schema_cache.cached_verdict("key0") is None
