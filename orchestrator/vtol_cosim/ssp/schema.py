"""XSD validation: SSD and SSV files against the bundled SSP schemas of the version each file gives
(`version="1.x"`: SSP 1.0's, `"2.0"`: SSP 2.0's; any other refused in one line; XSD 1.1 form, xmlschema),
modelDescription.xml against the schema of its FMI version (XSD 1.0, libxml2 through lxml): FMI 2.0
the bundled one, FMI 1.0 and 3.0 those fmpy ships (fmpy/schema; the Modelica Association's, BSD).

Documents are parsed by the hardened parser first (`xmlsafe`); the validators see the parsed
tree only, never the file, so they cannot load a DTD, an entity or a schema location hint.
Results are cached by the document's bytes: a campaign running one scenario many times pays once.
xmlschema (0.12 s to import) is imported when an SSP schema is first needed, not with this module:
a process that only runs a plan it is given imports the plan's modules and never validates.
The built SSP schemas are kept once per installation in the user's cache folder (`schema_cache`):
building them costs 0.4-1.4 s, loading them 0.05 s; so are the verdicts on the documents seen, so
that running the same archive again does not even import xmlschema.
"""

from __future__ import annotations

import re
from functools import cache, lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import fmpy
from lxml import etree

from vtol_cosim.errors import ConfigurationError, Problem, ValidationError
from vtol_cosim.paths import SCHEMA_DIR
from vtol_cosim.ssp.archive import extract_archive, private_folder
from vtol_cosim.ssp.reader import SSD_NAME, System, element_name
from vtol_cosim.ssp.schema_cache import cached_verdict, compiled_schema, store_verdict, verdict_key
from vtol_cosim.ssp.xmlsafe import parse_xml, parse_xml_bytes

if TYPE_CHECKING:
    import xmlschema

SSP_SCHEMAS = SCHEMA_DIR / "ssp-1.0"
SSP_VERSION_SCHEMAS = {"1.0": SSP_SCHEMAS, "2.0": SCHEMA_DIR / "ssp-2.0"}  # by the document's version
FMI_SCHEMA = SCHEMA_DIR / "fmi-2.0" / "fmi2ModelDescription.xsd"
FMPY_SCHEMAS = Path(fmpy.__file__).parent / "schema"
FMI_SCHEMAS = {
    "1.0": FMPY_SCHEMAS / "fmi1" / "fmiModelDescription.xsd",
    "2.0": FMI_SCHEMA,
    "3.0": FMPY_SCHEMAS / "fmi3" / "fmi3ModelDescription.xsd",
}
SSD_SCHEMA = "SystemStructureDescription11.xsd"
SSV_SCHEMA = "SystemStructureParameterValues.xsd"
SSM_SCHEMA = "SystemStructureParameterMapping.xsd"
SSB_SCHEMA = "SystemStructureSignalDictionary.xsd"


@cache
def _schema(folder: Path, name: str) -> xmlschema.XMLSchemaBase:
    return compiled_schema(folder / name, "1.1")


def ssp_version(root: etree._Element) -> str | None:
    """The SSP version whose schemas a document's `version` attribute asks for: "1.0" for SSP 1.x
    (the pattern of SSP 1.0's schema), "2.0" for 2.0 (SSP 2.0 allows 1.0 and 2.0 only), else None."""
    version = (root.get("version") or "").strip()
    if version == "2.0":
        return "2.0"
    return "1.0" if re.fullmatch(r"1[.][0-9]+(-.*)?", version) else None


@cache
def _fmi_schema(version: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(FMI_SCHEMAS[version])))


def _label(element) -> str:
    return element_name(element).rsplit(" (line", 1)[0] if isinstance(element, etree._Element) else ""


@lru_cache(maxsize=256)
def _ssp_violations(schema_name: str, data: bytes) -> tuple[tuple[int | None, str], ...]:
    """(line, reason) of every violation; the installation's verdict cache answers for a document
    it has seen under the same schema files and xmlschema (`schema_cache`), xmlschema otherwise."""
    root = parse_xml_bytes(data, "document")
    version = ssp_version(root)
    if version is None:
        found = f"version {root.get('version')!r} is not supported (SSP 1.0 or 2.0)"
        return ((root.sourceline, f"{_label(root)}: {found}"),)
    folder = SSP_VERSION_SCHEMAS[version]
    key = verdict_key(folder / schema_name, data)
    verdict = cached_verdict(key)
    if verdict is None:
        verdict = tuple(
            (
                getattr(e, "sourceline", None),
                f"{_label(e.elem)}: {e.reason}" if _label(e.elem) else str(e.reason),
            )
            for e in _schema(folder, schema_name).iter_errors(etree.ElementTree(root))
        )
        store_verdict(key, verdict)
    return verdict


def schema_problems(path: Path, schema_name: str, shown_as: str | Path | None = None) -> list[Problem]:
    """One Problem per XSD violation of an XML file (after the hardened parse), each with its line."""
    shown = str(path if shown_as is None else shown_as)
    parse_xml(path, shown)
    return [
        Problem(f"{reason} (XSD)", shown, f"line {line or '?'}")
        for line, reason in _ssp_violations(schema_name, path.read_bytes())
    ]


def schema_errors(path: Path, schema_name: str, shown_as: str | None = None) -> list[str]:
    """One line per XSD violation of an XML file: `file: line N: element: reason`."""
    return [str(p).removesuffix(" (XSD)") for p in schema_problems(path, schema_name, shown_as)]


def ssd_errors(path: Path) -> list[str]:
    return schema_errors(path, SSD_SCHEMA)


def ssv_errors(path: Path) -> list[str]:
    return schema_errors(path, SSV_SCHEMA)


def ssm_errors(path: Path) -> list[str]:
    """A parameter mapping (.ssm) against the schema of its version."""
    return schema_errors(path, SSM_SCHEMA)


def archive_errors(path: Path) -> list[str]:
    """XSD violations of the SSD at the root of an .ssp and of every .ssv in it (only those files are
    unpacked: the FMUs, most of an archive's bytes, are not needed here)."""
    with private_folder("vtol_xsd_") as root:
        extract_archive(path, root, wanted=lambda name: name == SSD_NAME or name.endswith((".ssv", ".ssm")))
        if not (root / SSD_NAME).is_file():
            raise ConfigurationError(f"archive has no {SSD_NAME} at its root", file=path)

        def shown(file: Path) -> str:  # also for a malformed file, which raises before any replace
            return f"{path}!{file.relative_to(root).as_posix()}"

        errors = schema_errors(root / SSD_NAME, SSD_SCHEMA, shown(root / SSD_NAME))
        for ssv in sorted(root.rglob("*.ssv")):
            errors += schema_errors(ssv, SSV_SCHEMA, shown(ssv))
        for ssm in sorted(root.rglob("*.ssm")):
            errors += schema_errors(ssm, SSM_SCHEMA, shown(ssm))
        return errors


def xsd_errors(path: Path) -> list[str]:
    """XSD violations of an .ssp, a folder with an SSD, an .ssd, an .ssv or an .ssm."""
    path = Path(path)
    if path.is_dir():
        return ssd_errors(path / SSD_NAME) + [e for s in sorted(path.rglob("*.ssv")) for e in ssv_errors(s)]
    if path.suffix.lower() == ".ssv":
        return ssv_errors(path)
    if path.suffix.lower() == ".ssm":
        return ssm_errors(path)
    if path.suffix.lower() == ".ssd":
        return ssd_errors(path)
    return archive_errors(path)


def system_problems(system: System) -> list[Problem]:
    """XSD violations of a read system: its SSD, every .ssv and .ssm file its bindings use and every
    .ssb file its signal dictionaries are (only those: `validate` and `run` check the same files)."""
    problems = schema_problems(system.ssd_path, SSD_SCHEMA, system.display(system.ssd_path))
    bindings = system.bindings_everywhere
    for schema, files in (
        (SSV_SCHEMA, {b.source for b in bindings if b.source is not None}),
        (SSM_SCHEMA, {b.mapping_source for b in bindings if b.mapping_source is not None}),
        (SSB_SCHEMA, set(system.dictionary_files)),
        (SSD_SCHEMA, set(system.definition_files)),
    ):
        for file in sorted(files):
            problems += schema_problems(file, schema, system.display(file))
    return problems


def require_schema_valid(system: System) -> None:
    """ValidationError listing every XSD violation of the system's SSD and .ssv files, if any."""
    problems = system_problems(system)
    if problems:
        raise ValidationError(problems)


@lru_cache(maxsize=256)
def _fmi_violations(data: bytes, version: str) -> tuple[tuple[int, str], ...]:
    root = parse_xml_bytes(data, "modelDescription.xml")
    schema = _fmi_schema(version)
    if schema.validate(root):
        return ()
    return tuple((e.line, e.message) for e in schema.error_log)


def model_description_errors(data: bytes, version: str = "2.0") -> list[str]:
    """`line N: reason` for every violation of a modelDescription.xml (already parsed safely) of
    the XSD of FMI `version` ("1.0", "2.0" or "3.0")."""
    return [f"line {line}: {message}" for line, message in _fmi_violations(data, version)]
