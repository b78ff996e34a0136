"""The corpus of bad inputs: each case writes its files and gives the command line that must refuse them.

Every case starts from one good system (`BASE_SSD`: a gain and an integrator in a loop, the
Faulty toy fed by the gain; an inline Real, an inline Integer and a .ssv binding) and changes one
thing, so that the refusal can only come from that change. `Case.words` are what the one-line
message must contain (the file, element or variable named), `Case.code` the exit code.
"""

from __future__ import annotations

import io
import os
import shutil
import stat
import subprocess
import sys
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from vtol_cosim.errors import EXIT_BAD_INPUT

NS = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'
)


def _inline(name: str, parameter: str, typed: str) -> str:
    return (
        "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
        f'<ssv:ParameterSet version="1.0" name="{name}"><ssv:Parameters>'
        f'<ssv:Parameter name="{parameter}">{typed}</ssv:Parameter>'
        "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>"
        "</ssd:ParameterBindings>"
    )


BASE_SSD = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="corpus">
  <ssd:System name="corpus">
    <ssd:Elements>
      <ssd:Component name="G" source="Gain.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
        </ssd:Connectors>
        {_inline("G", "k", '<ssv:Real value="-1"/>')}
      </ssd:Component>
      <ssd:Component name="I" source="Integrator.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding source="I.ssv"/></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="F" source="Faulty.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="s"/></ssd:Connector>
        </ssd:Connectors>
        {_inline("F", "mode", '<ssv:Integer value="0"/>')}
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="I" startConnector="x" endElement="G" endConnector="u"/>
      <ssd:Connection startElement="G" startConnector="y" endElement="I" endConnector="u"/>
      <ssd:Connection startElement="G" startConnector="y" endElement="F" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1">
    <ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>
      <osp:FixedStepAlgorithm baseStepSize="0.1"/>
    </osp:Algorithm></ssc:Annotation></ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""

BASE_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="I">
  <ssv:Parameters>
    <ssv:Parameter name="x0"><ssv:Real value="1"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""

FMUS = ("Gain", "Integrator", "Faulty")
SECRET = "TOP-SECRET-do-not-leak"


def changed(text: str, old: str, new: str) -> str:
    """`text` with the first `old` replaced (which must be there: a case must change something)."""
    assert old in text, f"corpus: {old!r} is not in the base document"
    return text.replace(old, new, 1)


def zip_bytes(entries: list[tuple[str | zipfile.ZipInfo, bytes]]) -> bytes:
    """A zip archive (deflated) of (name or ZipInfo, bytes) entries, in that order."""
    buffer = io.BytesIO()
    with warnings.catch_warnings(), zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as zf:
        warnings.simplefilter("ignore")  # duplicate names are what some cases want
        for name, data in entries:
            zf.writestr(name, data)
    return buffer.getvalue()


class Workspace:
    """A test's folder: systems, archives and doctored FMUs written into it from the base system."""

    def __init__(self, root: Path, fmu_dir: Path) -> None:
        self.root = root
        self.fmu_dir = fmu_dir
        self.out = root / "out"
        self.secret = root / "secret.txt"
        self.secret.write_text(SECRET)

    def system(self, ssd: str = BASE_SSD, ssv: str | bytes = BASE_SSV, name: str = "sys") -> Path:
        """A system folder: the SSD, I.ssv and the toy FMUs."""
        folder = self.root / name
        folder.mkdir(parents=True, exist_ok=True)
        for fmu in FMUS:
            if not (folder / f"{fmu}.fmu").exists():
                shutil.copy(self.fmu_dir / f"{fmu}.fmu", folder / f"{fmu}.fmu")
        self.write(folder / "SystemStructure.ssd", ssd)
        self.write(folder / "I.ssv", ssv)
        return folder

    @staticmethod
    def write(path: Path, data: str | bytes) -> Path:
        path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
        return path

    def archive_entries(self, folder: Path | None = None) -> list[tuple[str, bytes]]:
        folder = folder or self.system()
        return [(f.name, f.read_bytes()) for f in sorted(folder.iterdir())]

    def archive(self, data: bytes, name: str = "bad.ssp") -> Path:
        return self.write(self.root / name, data)

    def fmu(self, name: str, replace: dict[str, bytes] | None = None, add=(), drop=()) -> bytes:
        """The bytes of toy FMU `name` with entries replaced, added or dropped."""
        replace = replace or {}
        with zipfile.ZipFile(self.fmu_dir / f"{name}.fmu") as zf:
            entries = [
                (i.filename, replace.get(i.filename, zf.read(i)))
                for i in zf.infolist()
                if i.filename not in drop
            ]
        return zip_bytes(entries + list(add))

    def model_description(self, name: str) -> str:
        with zipfile.ZipFile(self.fmu_dir / f"{name}.fmu") as zf:
            return zf.read("modelDescription.xml").decode()

    def run(self, source: Path | str, *options: str) -> list[str]:
        return ["run", str(source), "--out", str(self.out), *options]


def run_command(argv: list[str], timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    """`vtol-cosim ARGV` in a fresh process, as a user runs it; output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "vtol_cosim.cli", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@dataclass(frozen=True)
class Case:
    """One bad input: `make` writes it and returns the argv; the message must hold `words`."""

    id: str
    make: Callable[[Workspace], list[str]]
    words: tuple[str, ...]
    code: int = EXIT_BAD_INPUT
    limits: dict = field(default_factory=dict)  # module attributes to lower for this case (zip bombs)


CASES: list[Case] = []


def case(id: str, *words: str, code: int = EXIT_BAD_INPUT, **limits):
    def register(make: Callable[[Workspace], list[str]]) -> Callable[[Workspace], list[str]]:
        CASES.append(Case(id, make, words, code, limits))
        return make

    return register


def _ssd(ws: Workspace, old: str, new: str, *options: str) -> list[str]:
    return ws.run(ws.system(changed(BASE_SSD, old, new)), *options)


def _ssv(ws: Workspace, old: str, new: str) -> list[str]:
    return ws.run(ws.system(ssv=changed(BASE_SSV, old, new)))


def _with_fmu(ws: Workspace, fmu: str, data: bytes) -> list[str]:
    folder = ws.system()
    ws.write(folder / f"{fmu}.fmu", data)
    return ws.run(folder)


# -- archives ---------------------------------------------------------------------------------
@case("archive-not-a-zip", "bad.ssp", "not a valid SSP archive")
def _(ws):
    return ws.run(ws.archive(b"this is plain text, not a zip archive\n"))


@case("archive-empty-file", "bad.ssp", "not a valid SSP archive")
def _(ws):
    return ws.run(ws.archive(b""))


@case("archive-empty-zip", "bad.ssp", "no SystemStructure.ssd")
def _(ws):
    return ws.run(ws.archive(zip_bytes([])))


@case("archive-truncated-half", "bad.ssp", "not a valid SSP archive")
def _(ws):
    data = zip_bytes(ws.archive_entries())
    return ws.run(ws.archive(data[: len(data) // 2]))


@case("archive-truncated-end", "bad.ssp", "not a valid SSP archive")
def _(ws):
    return ws.run(ws.archive(zip_bytes(ws.archive_entries())[:-30]))


@case("archive-corrupt-entry", "bad.ssp", "SystemStructure.ssd", "cannot be unpacked")
def _(ws):
    entries = [(n, d) for n, d in ws.archive_entries() if n == "SystemStructure.ssd"]
    data = bytearray(zip_bytes(entries))
    middle = len("SystemStructure.ssd") + 30 + 40  # inside the deflated data of the only entry
    data[middle] ^= 0xFF
    return ws.run(ws.archive(bytes(data)))


@case("archive-dotdot-entry", "bad.ssp", "'../evil.txt'", "outside the extraction folder")
def _(ws):
    return ws.run(ws.archive(zip_bytes([*ws.archive_entries(), ("../evil.txt", b"x")])))


@case("archive-absolute-entry", "bad.ssp", "'/tmp/vtol-evil.txt'", "outside the extraction folder")
def _(ws):
    return ws.run(ws.archive(zip_bytes([*ws.archive_entries(), ("/tmp/vtol-evil.txt", b"x")])))


@case("archive-backslash-entry", "bad.ssp", "evil.txt", "outside the extraction folder")
def _(ws):
    return ws.run(ws.archive(zip_bytes([*ws.archive_entries(), ("..\\evil.txt", b"x")])))


@case("archive-symlink-entry", "bad.ssp", "'resources/link'", "symbolic link")
def _(ws):
    link = zipfile.ZipInfo("resources/link")
    link.create_system = 3
    link.external_attr = (stat.S_IFLNK | 0o777) << 16
    return ws.run(ws.archive(zip_bytes([*ws.archive_entries(), (link, b"/etc")])))


@case("archive-duplicate-entry", "bad.ssp", "'SystemStructure.ssd'", "appears twice")
def _(ws):
    entries = ws.archive_entries()
    return ws.run(ws.archive(zip_bytes([*entries, ("SystemStructure.ssd", BASE_SSD.encode())])))


@case("archive-encrypted-entry", "bad.ssp", "'SystemStructure.ssd'", "encrypted")
def _(ws):
    data = bytearray(zip_bytes([("SystemStructure.ssd", BASE_SSD.encode())]))
    for signature, offset in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):  # general-purpose flag bit 0
        at = data.find(signature) + offset
        data[at] |= 0x01
    return ws.run(ws.archive(bytes(data)))


@case("archive-bomb", "bad.ssp", "would unpack to", "more than", MAX_TOTAL_BYTES=1 << 20)
def _(ws):
    return ws.run(ws.archive(zip_bytes([*ws.archive_entries(), ("resources/zeros", bytes(2 << 20))])))


@case("archive-without-ssd", "bad.ssp", "no SystemStructure.ssd at its root")
def _(ws):
    return ws.run(ws.archive(zip_bytes([("resources/SystemStructure.ssd", BASE_SSD.encode())])))


@case("archive-ssd-is-a-folder", "bad.ssp", "no SystemStructure.ssd at its root")
def _(ws):
    return ws.run(ws.archive(zip_bytes([("SystemStructure.ssd/", b""), ("SystemStructure.ssd/x", b"")])))


@case("archive-fmu-with-dotdot-entry", "Gain.fmu", "'../../evil.so'", "outside the extraction folder")
def _(ws):
    return _with_fmu(ws, "Gain", ws.fmu("Gain", add=[("../../evil.so", b"x")]))


@case("archive-message-names-the-entry", "bad.ssp!SystemStructure.ssd", "line", "ssd:Componen")
def _(ws):
    folder = ws.system(changed(BASE_SSD, '<ssd:Component name="I"', '<ssd:Component name="I" bogus="1"'))
    return ws.run(ws.archive(zip_bytes(ws.archive_entries(folder))))


# -- hostile and broken XML -------------------------------------------------------------------
def _xxe(ws: Workspace, root: str) -> str:
    return (
        f'<?xml version="1.0"?>\n<!DOCTYPE {root} [<!ENTITY secret SYSTEM "{ws.secret.as_uri()}">]>\n'
        f"<{root}>&secret;</{root}>\n"
    )


BOMB = (
    '<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">'
    + "".join(
        f'<!ENTITY lol{i} "{("&lol" + str(i - 1) + ";") * 10 if i > 1 else "&lol;" * 10}">'
        for i in range(1, 10)
    )
    + "]>\n<lolz>&lol9;</lolz>\n"
)


@case("xml-ssd-external-entity", "SystemStructure.ssd", "DTDs and entity declarations are refused")
def _(ws):
    return ws.run(ws.system(_xxe(ws, "ssd:SystemStructureDescription")))


@case("xml-ssd-entity-bomb", "SystemStructure.ssd", "DTDs and entity declarations are refused")
def _(ws):
    return ws.run(ws.system(BOMB))


@case("xml-ssd-doctype-utf16", "SystemStructure.ssd", "DTDs and entity declarations are refused")
def _(ws):
    text = _xxe(ws, "x").replace('<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-16"?>')
    return ws.run(ws.system(text.encode("utf-16")))


@case("xml-ssd-external-dtd", "SystemStructure.ssd", "DTDs and entity declarations are refused")
def _(ws):
    return ws.run(
        ws.system(changed(BASE_SSD, "\n<ssd:", '\n<!DOCTYPE x SYSTEM "http://localhost:9/x.dtd">\n<ssd:'))
    )


@case("xml-ssv-external-entity", "I.ssv", "DTDs and entity declarations are refused")
def _(ws):
    return ws.run(ws.system(ssv=_xxe(ws, "ssv:ParameterSet")))


@case("xml-ssv-entity-bomb", "I.ssv", "DTDs and entity declarations are refused")
def _(ws):
    return ws.run(ws.system(ssv=BOMB))


@case("xml-model-description-external-entity", "Gain.fmu!modelDescription.xml", "DTDs and entity")
def _(ws):
    text = ws.model_description("Gain").replace(
        "<fmiModelDescription", _xxe(ws, "x").split("\n")[1] + "\n<fmiModelDescription", 1
    )
    return _with_fmu(ws, "Gain", ws.fmu("Gain", {"modelDescription.xml": text.encode()}))


@case("xml-model-description-bomb", "Gain.fmu!modelDescription.xml", "DTDs and entity")
def _(ws):
    return _with_fmu(ws, "Gain", ws.fmu("Gain", {"modelDescription.xml": BOMB.encode()}))


@case("xml-ssd-malformed", "SystemStructure.ssd", "malformed XML")
def _(ws):
    return ws.run(ws.system(BASE_SSD.replace("</ssd:Elements>", "")))


@case("xml-ssd-truncated", "SystemStructure.ssd", "malformed XML")
def _(ws):
    return ws.run(ws.system(BASE_SSD[: len(BASE_SSD) // 2]))


@case("xml-ssd-empty", "SystemStructure.ssd", "malformed XML")
def _(ws):
    return ws.run(ws.system(""))


@case("xml-ssd-bad-bytes-for-encoding", "SystemStructure.ssd", "malformed XML")
def _(ws):
    return ws.run(ws.system(changed(BASE_SSD, 'name="corpus">', 'name="caf\xe9">').encode("latin-1")))


@case("xml-ssd-unknown-encoding", "SystemStructure.ssd", "malformed XML", "klingon")
def _(ws):
    return ws.run(ws.system(changed(BASE_SSD, 'encoding="UTF-8"', 'encoding="klingon"')))


@case("xml-ssd-wrong-root", "SystemStructure.ssd", "expected ssd:SystemStructureDescription")
def _(ws):
    return ws.run(ws.system(BASE_SSV))


@case("xml-ssv-malformed", "I.ssv", "malformed XML")
def _(ws):
    return _ssv(ws, "</ssv:Parameters>", "")


@case("xml-model-description-malformed", "Gain.fmu!modelDescription.xml", "malformed XML")
def _(ws):
    return _with_fmu(ws, "Gain", ws.fmu("Gain", {"modelDescription.xml": b"<fmiModelDescription"}))


# -- schemas ------------------------------------------------------------------------------------
@case("xsd-ssd-unknown-attribute", "SystemStructure.ssd", "line 12", "'bogus' attribute not allowed", "(XSD)")
def _(ws):
    return _ssd(ws, '<ssd:Component name="I"', '<ssd:Component bogus="1" name="I"')


@case("xsd-ssd-bad-kind", "SystemStructure.ssd", "line 7", "sideways", "(XSD)")
def _(ws):
    return _ssd(ws, 'kind="input"', 'kind="sideways"')


@case("xsd-ssv-unknown-element", "I.ssv", "line 2", "ssv:ParameterSet 'I'", "ssv:Bogus", "(XSD)")
def _(ws):
    return _ssv(ws, "</ssv:Parameters>", "</ssv:Parameters><ssv:Bogus/>")


@case("xsd-fmi-model-description", "Gain.fmu!modelDescription.xml", "line", "Bogus", "FMI 2.0 XSD")
def _(ws):
    text = ws.model_description("Gain").replace("<ModelVariables>", "<Bogus/><ModelVariables>", 1)
    return _with_fmu(ws, "Gain", ws.fmu("Gain", {"modelDescription.xml": text.encode()}))


@case("fmu-without-binary", "Gain.fmu", "no binary for this platform", "binaries/")
def _(ws):
    with zipfile.ZipFile(ws.fmu_dir / "Gain.fmu") as zf:
        binaries = [n for n in zf.namelist() if n.startswith("binaries/")]
    return _with_fmu(ws, "Gain", ws.fmu("Gain", drop=binaries))


@case("fmu-model-identifier-path", "Gain.fmu", "modelIdentifier", "not a C name")
def _(ws):
    text = ws.model_description("Gain").replace('modelIdentifier="Gain"', 'modelIdentifier="../../x/Gain"', 1)
    return _with_fmu(ws, "Gain", ws.fmu("Gain", {"modelDescription.xml": text.encode()}))


@case("fmu-not-a-zip", "ssd:Component 'G' (line 5)", "Gain.fmu", "not a valid FMU")
def _(ws):
    return _with_fmu(ws, "Gain", b"not an FMU")


@case("fmu-without-model-description", "Gain.fmu", "no modelDescription.xml")
def _(ws):
    return _with_fmu(ws, "Gain", ws.fmu("Gain", drop=["modelDescription.xml"]))


# -- the system ---------------------------------------------------------------------------------
@case("ssd-missing-fmu", "ssd:Component 'G' (line 5)", "Nothing.fmu", "FMU not found")
def _(ws):
    return _ssd(ws, 'source="Gain.fmu"', 'source="Nothing.fmu"')


@case("ssd-unknown-component", "ssd:Connection Z.x -> G.u", "unknown component 'Z'")
def _(ws):
    return _ssd(
        ws,
        'startElement="I" startConnector="x" endElement="G"',
        'startElement="Z" startConnector="x" endElement="G"',
    )


@case("ssd-unknown-connector", "ssd:Connection I.x -> G.w", "G has no connector 'w'")
def _(ws):
    return _ssd(ws, 'endElement="G" endConnector="u"', 'endElement="G" endConnector="w"')


@case("ssd-connector-not-in-fmu", "ssd:Connector 'G.w' (line", "Gain.fmu has no variable 'w'")
def _(ws):
    return _ssd(
        ws,
        '<ssd:Connector name="u" kind="input"><ssc:Real unit="m"/>',
        '<ssd:Connector name="w" kind="input"><ssc:Real unit="m"/>',
    )


@case("ssd-connector-type-mismatch", "ssd:Connector 'G.u' (line 7)", "type ssc:Integer", "Real")
def _(ws):
    return _ssd(
        ws,
        '<ssd:Connector name="u" kind="input"><ssc:Real unit="m"/>',
        '<ssd:Connector name="u" kind="input"><ssc:Integer/>',
    )


@case("ssd-connector-causality-mismatch", "ssd:Connector 'G.u' (line 7)", "kind 'output'", "input")
def _(ws):
    return _ssd(
        ws,
        '<ssd:Connector name="u" kind="input"><ssc:Real unit="m"/>',
        '<ssd:Connector name="u" kind="output"><ssc:Real unit="m"/>',
    )


@case("ssd-connection-from-an-input", "ssd:Connection G.u -> I.u", "G.u is an input", "must be an output")
def _(ws):
    return _ssd(
        ws,
        'startElement="G" startConnector="y" endElement="I"',
        'startElement="G" startConnector="u" endElement="I"',
    )


@case("ssd-connection-into-an-output", "ssd:Connection I.x -> G.y", "G.y is an output", "must be an input")
def _(ws):
    return _ssd(ws, 'endElement="G" endConnector="u"', 'endElement="G" endConnector="y"')


@case("ssd-connection-into-a-parameter", "ssd:Connection G.y -> F.mode", "F.mode is a parameter")
def _(ws):
    text = changed(BASE_SSD, 'endElement="F" endConnector="u"', 'endElement="F" endConnector="mode"')
    text = changed(
        text,
        '<ssd:Connector name="y" kind="output"><ssc:Real unit="s"/>',
        '<ssd:Connector name="y" kind="output"><ssc:Real unit="s"/></ssd:Connector><ssd:Connector name="mode" kind="parameter"><ssc:Integer/>',
    )
    return ws.run(ws.system(text))


@case("ssd-two-sources-into-one-input", "ssd:Connection F.y -> I.u", "input already fed by G.y")
def _(ws):
    return _ssd(
        ws,
        "</ssd:Connections>",
        '<ssd:Connection startElement="F" startConnector="y" endElement="I" endConnector="u" suppressUnitConversion="true"/></ssd:Connections>',
    )


@case("ssd-unit-mismatch", "ssd:Connection F.y -> I.u", "'s'", "cannot convert", "'m/s'")
def _(ws):
    return _ssd(
        ws,
        'startElement="G" startConnector="y" endElement="I"',
        'startElement="F" startConnector="y" endElement="I"',
    )


@case("ssd-duplicate-component", "ssd:Component 'G'", "two components have this name")
def _(ws):
    return _ssd(ws, '<ssd:Component name="I"', '<ssd:Component name="G"')


@case("ssd-duplicate-connector", "ssd:Connector 'u' (line 8)", "two connectors")
def _(ws):
    return _ssd(
        ws,
        '<ssd:Connector name="y" kind="output"><ssc:Real unit="m/s"/>',
        '<ssd:Connector name="u" kind="output"><ssc:Real unit="m/s"/>',
    )


@case("ssd-component-without-source", "ssd:Component 'G' (line 5)", "attribute 'source' is missing")
def _(ws):
    return _ssd(ws, ' source="Gain.fmu"', "")


@case(
    "ssd-uri-outside-the-archive",
    "bad.ssp!SystemStructure.ssd",
    "ssd:Component 'G' (line 5)",
    "'../Gain.fmu'",
    "outside the system's folder",
)
def _(ws):
    """A folder may reach FMUs beside it (tests/interop/test_fmi_versions.py); an archive stays sealed."""
    folder = ws.system(changed(BASE_SSD, 'source="Gain.fmu"', 'source="../Gain.fmu"'), name="sealed")
    shutil.copy(folder / "Gain.fmu", ws.root / "Gain.fmu")
    return ws.run(ws.archive(zip_bytes(ws.archive_entries(folder))))


@case("ssd-uri-with-a-host", "ssd:Component 'G' (line 5)", "only relative file URIs")
def _(ws):
    return _ssd(ws, 'source="Gain.fmu"', 'source="http://example.org/Gain.fmu"')


@case("ssd-parameter-set-not-found", "ssd:ParameterBinding (line 17)", "'nothing.ssv' not found")
def _(ws):
    return _ssd(ws, 'source="I.ssv"', 'source="nothing.ssv"')


@case(
    "ssd-parameter-mapping-missing", "ssd:ParameterMapping (line 17)", "parameter mapping 'I.ssm' not found"
)
def _(ws):
    mapping = (
        '<ssd:ParameterBinding source="I.ssv"><ssd:ParameterMapping source="I.ssm"/></ssd:ParameterBinding>'
    )
    return _ssd(ws, '<ssd:ParameterBinding source="I.ssv"/>', mapping)


@case("ssd-non-finite-transformation", "ssc:LinearTransformation (line", "'factor'", "not a finite number")
def _(ws):
    return _ssd(
        ws,
        'endElement="G" endConnector="u"/>',
        'endElement="G" endConnector="u"><ssc:LinearTransformation factor="NaN"/></ssd:Connection>',
    )


@case("ssd-event-parameter-unknown", "F.t_nothing", "event-time parameter")
def _(ws):
    annotation = (
        '<ssd:Annotations><ssc:Annotation type="org.vtol-cosim"><vc:EventTimes xmlns:vc="https://github.com/'
        'vtol-cosim/ssp-annotations" parameters="t_nothing"/></ssc:Annotation></ssd:Annotations></ssd:Component>\n    </ssd:Elements>'
    )
    return _ssd(ws, "</ssd:Component>\n    </ssd:Elements>", annotation)


@case("ssd-step-cost-not-positive", "SystemStructure.ssd", "vc:StepCost", "microseconds", "-3")
def _(ws):
    annotation = (
        '<ssd:Annotations><ssc:Annotation type="org.vtol-cosim"><vc:StepCost xmlns:vc="https://github.com/'
        'vtol-cosim/ssp-annotations" microseconds="-3"/></ssc:Annotation></ssd:Annotations></ssd:Component>\n'
        "    </ssd:Elements>"
    )
    return _ssd(ws, "</ssd:Component>\n    </ssd:Elements>", annotation)


@case("ssd-stop-before-start", "SystemStructure.ssd", "ssd:DefaultExperiment", "after")
def _(ws):
    return _ssd(ws, 'stopTime="1"', 'stopTime="-1"')


@case("ssd-zero-step", "SystemStructure.ssd", "baseStepSize", "positive")
def _(ws):
    return _ssd(ws, 'baseStepSize="0.1"', 'baseStepSize="0"')


@case("ssd-no-stop-time", "SystemStructure.ssd", "no stop time")
def _(ws):
    return _ssd(ws, ' stopTime="1"', "")


@case("source-folder-without-ssd", "empty", "folder has no SystemStructure.ssd")
def _(ws):
    (ws.root / "empty").mkdir()
    return ws.run(ws.root / "empty")


@case("source-unknown-scenario", "no-such-scenario", "unknown scenario", "simultaneous", "staggered")
def _(ws):
    return ws.run("no-such-scenario")


# -- parameter values ---------------------------------------------------------------------------
@case("ssv-non-finite-value", "I.ssv", "ssv:Real (line 4)", "'value'", "'INF'")
def _(ws):
    return _ssv(ws, 'value="1"', 'value="INF"')


@case("ssv-not-a-number", "I.ssv", "ssv:Real (line 4)", "'value'", "'one'")
def _(ws):
    return _ssv(ws, 'value="1"', 'value="one"')


@case("ssv-calculated-output", "I.ssv", "ssv:Parameter 'x' (line 4)", "I.x is an output the FMU calculates")
def _(ws):
    return _ssv(ws, 'name="x0"', 'name="x"')


@case("ssv-type-mismatch", "I.ssv", "ssv:Parameter 'x0' (line 4)", "ssv:Boolean given for a Real")
def _(ws):
    return _ssv(ws, '<ssv:Real value="1"/>', '<ssv:Boolean value="true"/>')


@case("ssd-inline-integer-out-of-range", "ssv:Parameter 'mode' (line 24)", "above the maximum 4")
def _(ws):
    return _ssd(ws, '<ssv:Integer value="0"/>', '<ssv:Integer value="9"/>')


@case("ssd-inline-integer-below-minimum", "ssv:Parameter 'mode' (line 24)", "below the minimum 0")
def _(ws):
    return _ssd(ws, '<ssv:Integer value="0"/>', '<ssv:Integer value="-1"/>')


@case("ssd-inline-integer-not-an-integer", "ssv:Integer (line 24)", "not a 32-bit integer", "'1.5'")
def _(ws):
    return _ssd(ws, '<ssv:Integer value="0"/>', '<ssv:Integer value="1.5"/>')


@case("ssd-inline-integer-too-big", "ssv:Integer (line 24)", "not a 32-bit integer", "'99999999999'")
def _(ws):
    return _ssd(ws, '<ssv:Integer value="0"/>', '<ssv:Integer value="99999999999"/>')


@case("ssd-inline-real-non-finite", "ssv:Real (line 10)", "not a finite number", "'-INF'")
def _(ws):
    return _ssd(ws, '<ssv:Real value="-1"/>', '<ssv:Real value="-INF"/>')


# -- the command line ---------------------------------------------------------------------------
@case("set-syntax", "--set", "'I.x0'", "Component.parameter=value")
def _(ws):
    return ws.run(ws.system(), "--set", "I.x0")


@case("set-unknown-component", "--set Z.k", "unknown component 'Z'", "F, G, I")
def _(ws):
    return ws.run(ws.system(), "--set", "Z.k=1")


@case("set-unknown-parameter", "--set G.gain", "G has no parameter 'gain'")
def _(ws):
    return ws.run(ws.system(), "--set", "G.gain=1")


@case("set-not-a-parameter", "--set I.x", "I.x is an output, not a parameter")
def _(ws):
    return ws.run(ws.system(), "--set", "I.x=1")


@case("set-wrong-type", "--set G.k", "a Real parameter", "'abc' is not a number")
def _(ws):
    return ws.run(ws.system(), "--set", "G.k=abc")


@case("set-non-finite", "--set I.x0", "'inf' is not finite")
def _(ws):
    return ws.run(ws.system(), "--set", "I.x0=inf")


@case("set-integer-not-integer", "--set F.mode", "an Integer parameter", "'2.5' is not an integer")
def _(ws):
    return ws.run(ws.system(), "--set", "F.mode=2.5")


@case("set-out-of-range", "--set F.mode", "above the maximum 4")
def _(ws):
    return ws.run(ws.system(), "--set", "F.mode=7")


@case("set-integer-overflow", "--set F.mode", "32-bit")
def _(ws):
    return ws.run(ws.system(), "--set", "F.mode=99999999999")


@case("step-zero", "--step", "positive")
def _(ws):
    return ws.run(ws.system(), "--step", "0")


@case("step-negative", "--step", "positive")
def _(ws):
    return ws.run(ws.system(), "--step", "-0.1")


@case("step-nan", "--step", "finite")
def _(ws):
    return ws.run(ws.system(), "--step", "nan")


@case("step-infinite", "--step", "finite")
def _(ws):
    return ws.run(ws.system(), "--step", "inf")


@case("step-longer-than-the-run", "--step", "longer than the run")
def _(ws):
    return ws.run(ws.system(), "--step", "5")


@case("step-too-many", "--step", "at a step of 1e-09 s", "more than 1e+08")
def _(ws):
    return ws.run(ws.system(), "--step", "1e-9")


@case("step-not-a-number", "--step", "invalid float value: 'abc'", "--help")
def _(ws):
    return ws.run(ws.system(), "--step", "abc")


@case("ssd-step-longer-than-the-run", "osp:FixedStepAlgorithm baseStepSize", "longer than the run")
def _(ws):
    return _ssd(ws, 'baseStepSize="0.1"', 'baseStepSize="2"')


@case("stop-negative", "--stop", "must be after the start time")
def _(ws):
    return ws.run(ws.system(), "--stop", "-1")


@case("stop-nan", "--stop", "finite")
def _(ws):
    return ws.run(ws.system(), "--stop", "nan")


@case("stop-not-a-number", "--stop", "invalid float value: 'soon'")
def _(ws):
    return ws.run(ws.system(), "--stop", "soon")


@case("seed-not-a-number", "--seed", "invalid int value: 'x'")
def _(ws):
    return ws.run(ws.system(), "--seed", "x")


@case("seed-below-minimum", "--seed -1", "F.seed", "below the minimum 0")
def _(ws):
    return ws.run(ws.system(), "--seed", "-1")


@case("seed-overflow", "--seed", "F.seed", "32-bit")
def _(ws):
    return ws.run(ws.system(), "--seed", str(2**40))


@case("seed-without-a-seed-parameter", "--seed", "no component has an Integer parameter 'seed'")
def _(ws):
    text = (
        BASE_SSD[: BASE_SSD.index('      <ssd:Component name="F"')]
        + BASE_SSD[BASE_SSD.index("    </ssd:Elements>") :]
    )
    text = changed(
        text, '<ssd:Connection startElement="G" startConnector="y" endElement="F" endConnector="u"/>', ""
    )
    return ws.run(ws.system(text), "--seed", "3")


@case("algorithm-unknown", "--algorithm", "invalid choice: 'newton'")
def _(ws):
    return ws.run(ws.system(), "--algorithm", "newton")


@case("out-is-a-file", "SystemStructure.ssd", "cannot create the output folder")
def _(ws):
    folder = ws.system()
    return ["run", str(folder), "--out", str(folder / "SystemStructure.ssd")]


@case("command-unknown", "invalid choice: 'fly'")
def _(ws):
    return ["fly"]


# -- round two (issue 13): inputs ---------------------------------------------------------------
TWICE = '<ssv:Parameter name="x0"><ssv:Real value="2"/></ssv:Parameter>\n  </ssv:Parameters>'


@case("ssv-parameter-twice", "I.ssv", "ssv:Parameter 'x0' (line 5)", "given twice")
def _(ws):
    return _ssv(ws, "\n  </ssv:Parameters>", "\n    " + TWICE)


@case("ssd-inline-parameter-twice", "SystemStructure.ssd", "ssv:Parameter 'k' (line 10)", "given twice")
def _(ws):
    return _ssd(
        ws,
        "</ssv:Parameter></ssv:Parameters>",
        '</ssv:Parameter><ssv:Parameter name="k"><ssv:Real value="2"/></ssv:Parameter></ssv:Parameters>',
    )


@case("set-arabic-indic-digits", "--set G.k", "'١٥'", "ASCII digits")
def _(ws):
    return ws.run(ws.system(), "--set", "G.k=١٥")


@case("set-integer-with-underscore", "--set F.mode", "'1_0'", "no '_'")
def _(ws):
    return ws.run(ws.system(), "--set", "F.mode=1_0")


@case("set-fullwidth-digits", "--set I.x0", "ASCII digits")
def _(ws):
    return ws.run(ws.system(), "--set", "I.x0=２")


@case("stop-arabic-indic-digits", "--stop", "invalid float value", "ASCII digits")
def _(ws):
    return ws.run(ws.system(), "--stop", "١")


@case("seed-with-underscore", "--seed", "invalid int value: '1_000'")
def _(ws):
    return ws.run(ws.system(), "--seed", "1_000")


@case("ssv-arabic-indic-digits", "I.ssv", "١")
def _(ws):
    return _ssv(ws, 'value="1"', 'value="١"')


def _fifo(ws: Workspace, name: str) -> Path:
    path = ws.root / name
    os.mkfifo(path)
    return path


@case("source-fifo", "pipe.ssp", "neither a file nor a folder")
def _(ws):
    return ws.run(_fifo(ws, "pipe.ssp"))


@case("validate-fifo", "pipe.ssd", "neither a file nor a folder")
def _(ws):
    return ["validate", str(_fifo(ws, "pipe.ssd"))]


@case("validate-device", "/dev/zero", "neither a file nor a folder")
def _(ws):
    return ["validate", "/dev/zero"]


@case("validate-archive-malformed-ssd", "bad.ssp!SystemStructure.ssd", "malformed XML")
def _(ws):
    folder = ws.system(BASE_SSD.replace("</ssd:Elements>", ""))
    return ["validate", str(ws.archive(zip_bytes(ws.archive_entries(folder))))]


@case("validate-archive-malformed-ssv", "bad.ssp!I.ssv", "malformed XML")
def _(ws):
    folder = ws.system(ssv=changed(BASE_SSV, "</ssv:Parameters>", ""))
    return ["validate", str(ws.archive(zip_bytes(ws.archive_entries(folder))))]


# -- round two: temporary space -----------------------------------------------------------------
def _component_named(ws: Workspace, name: str, command: str = "run") -> list[str]:
    folder = ws.system(changed(BASE_SSD, '<ssd:Component name="G"', f'<ssd:Component name="{name}"'))
    return ws.run(folder) if command == "run" else ["validate", str(folder)]


@case("component-name-with-slash", "ssd:Component '../../escape' (line 5)", "may not hold '/'")
def _(ws):
    return _component_named(ws, "../../escape")


@case("component-name-dotdot", "ssd:Component '..' (line 5)", "'.' or '..'")
def _(ws):
    return _component_named(ws, "..")


@case("component-name-backslash", "ssd:Component 'a\\b' (line 5)", "may not hold")
def _(ws):
    return _component_named(ws, "a\\b")


@case("validate-component-name-with-slash", "ssd:Component 'x/y' (line 5)", "may not hold '/'")
def _(ws):
    return _component_named(ws, "x/y", "validate")


@case("run-unpack-budget-folder", "Faulty.fmu", "this run to", "more than 2 MiB", MAX_RUN_BYTES=2 << 20)
def _(ws):  # Gain and Integrator (0.75 MB each unpacked) fit, Faulty is one too many
    return ws.run(ws.system())


@case("run-unpack-budget-archive", "bad.ssp", "this run to", "more than 1 MiB", MAX_RUN_BYTES=1 << 20)
def _(ws):  # the archive's 2.3 MB already
    return ws.run(ws.archive(zip_bytes(ws.archive_entries())))


# -- round two: misbehaving FMUs ----------------------------------------------------------------
def _with_module(ws: Workspace, fmu: str, entry: str, text: str) -> bytes:
    with zipfile.ZipFile(ws.fmu_dir / f"{fmu}.fmu") as zf:
        present = entry in zf.namelist()
    return ws.fmu(fmu, {entry: text.encode()}) if present else ws.fmu(fmu, add=[(entry, text.encode())])


@case("python-fmus-bundle-different-vtol-fmi", "Gain.fmu (component G)", "Integrator.fmu", "'vtol_fmi'")
def _(ws):
    return _with_fmu(ws, "Gain", _with_module(ws, "Gain", "resources/vtol_fmi/units.py", "# not the same\n"))


@case("python-fmus-bundle-different-helpers", "Gain.fmu (component G)", "Faulty.fmu", "'helper'")
def _(ws):
    folder = ws.system()
    ws.write(folder / "Gain.fmu", _with_module(ws, "Gain", "resources/helper.py", "SCALE = 1\n"))
    ws.write(folder / "Faulty.fmu", _with_module(ws, "Faulty", "resources/helper.py", "SCALE = 2\n"))
    return ws.run(folder)


def _cfault_system(ws: Workspace, description: str | None = None) -> Path:
    import pytest

    from .toys import HAVE_GCC

    if not HAVE_GCC:
        pytest.skip("the C toy FMU needs gcc")
    folder = ws.system(changed(BASE_SSD, 'source="Faulty.fmu"', 'source="CFault.fmu"'))
    replace = {} if description is None else {"modelDescription.xml": description.encode()}
    ws.write(folder / "CFault.fmu", ws.fmu("CFault", replace))
    return folder


def _cfault_description(old: str, new: str) -> str:
    from .toys import CFAULT_DESCRIPTION

    return changed(CFAULT_DESCRIPTION, old, new)


GUID = "{5c0d9a1e-cfa0-4000-8000-000000000001}"


@case("fmu-guid-of-another-build", "CFault.fmu!modelDescription.xml", "guid", "none of the 1 GUIDs")
def _(ws):
    return ws.run(_cfault_system(ws, _cfault_description(GUID, "{00000000-0000-4000-8000-00000000beef}")))


@case("fmu-guid-without-braces-of-another-build", "CFault.fmu", "none of the 1 GUIDs")
def _(ws):
    return ws.run(_cfault_system(ws, _cfault_description(GUID, "5c0d9a1e-cfa0-4000-8000-000000000002")))


FIXED_STEP = (
    'canHandleVariableCommunicationStepSize="true"',
    'canHandleVariableCommunicationStepSize="false"',
)


@case("fixed-step-fmu-shortened-last-step", "ssd:Component 'F'", "cannot handle variable", "10.5 steps")
def _(ws):
    return ws.run(_cfault_system(ws, _cfault_description(*FIXED_STEP)), "--stop", "1.05")


@case("fixed-step-fmu-attribute-absent", "ssd:Component 'F'", "cannot handle variable", "the last shorter")
def _(ws):
    absent = _cfault_description('canHandleVariableCommunicationStepSize="true"', "")
    return ws.run(_cfault_system(ws, absent), "--step", "0.3")


@case("fixed-step-fmu-step-split-at-an-event", "ssd:Component 'F'", "split at the event time 0.35 s")
def _(ws):
    events = (
        '<ssd:Annotations><ssc:Annotation type="org.vtol-cosim"><vc:EventTimes xmlns:vc="https://github.com/'
        'vtol-cosim/ssp-annotations" parameters="t_fail"/></ssc:Annotation></ssd:Annotations></ssd:Component>\n'
        "    </ssd:Elements>"
    )
    folder = _cfault_system(ws, _cfault_description(*FIXED_STEP))
    ws.write(
        folder / "SystemStructure.ssd",
        changed(
            changed(BASE_SSD, 'source="Faulty.fmu"', 'source="CFault.fmu"'),
            "</ssd:Component>\n    </ssd:Elements>",
            events,
        ),
    )
    return ws.run(folder, "--set", "F.t_fail=0.35")


# -- round two: time and memory -----------------------------------------------------------------
@case("stop-too-long-for-the-ssd-step", "--stop", "1e+12 s at a step of 0.1 s", "more than 1e+08")
def _(ws):
    return ws.run(ws.system(), "--stop", "1e12")


@case("ssd-step-too-short-for-its-stop", "osp:FixedStepAlgorithm baseStepSize", "more than 1e+08")
def _(ws):
    return _ssd(ws, 'baseStepSize="0.1"', 'baseStepSize="1e-9"')


# -- round two: output folders ------------------------------------------------------------------
@case("out-holds-a-folder-named-results-csv", "results.csv", "is a folder where the run writes a file")
def _(ws):
    (ws.out / "results.csv").mkdir(parents=True)
    return ws.run(ws.system())


@case("out-holds-a-folder-named-summary-json", "summary.json", "is a folder where the run writes a file")
def _(ws):
    (ws.out / "summary.json").mkdir(parents=True)
    return ws.run(ws.system())


@case("out-name-not-utf8", "out-\\udcff", "not valid UTF-8")
def _(ws):
    return ["run", str(ws.system()), "--out", str(ws.root / "out-\udcff")]


# -- checkpoints (docs/checkpoints.md; the bad checkpoint files themselves: tests/master/test_checkpoint.py)
@case("checkpoint-of-fmus-without-state", "G (Gain.fmu) cannot serialise its FMU state")
def _(ws):
    return ws.run(ws.system(), "--checkpoint-at", "0.5", "--checkpoint-out", str(ws.root / "at.vck"))


@case("from-into-fmus-without-state", "G (Gain.fmu) cannot serialise its FMU state")
def _(ws):
    ws.write(ws.root / "at.vck", b"VTOL-COSIM CHECKPOINT\n{}\n")
    return ws.run(ws.system(), "--from", str(ws.root / "at.vck"))


@case("checkpoint-at-without-a-file", "--checkpoint-at", "give --checkpoint-at and --checkpoint-out together")
def _(ws):
    return ws.run(ws.system(), "--checkpoint-at", "0.5")


@case("out-near-path-max", "the path of the output folder is too long")
def _(ws):
    base = f"{ws.root}/" + "/".join("d" * 200 for _ in range(19))
    return ["run", str(ws.system()), "--out", f"{base}/" + "e" * (4075 - len(base) - 1)]


@case("out-name-too-long", "the name of the output folder is too long")
def _(ws):
    return ["run", str(ws.system()), "--out", str(ws.root / ("o" * 256))]


# -- adaptive and extrapolation options (issue 27) ------------------------------------------------
@case("min-step-subnormal", "--min-step", "inf steps, more than 1e+08")
def _(ws):
    return ws.run(ws.system(), "--algorithm", "adaptive", "--min-step", "1e-320")


@case("min-step-tiny-tolerance-tinier", "--min-step", "1e+11 steps, more than 1e+08")
def _(ws):
    return ws.run(ws.system(), "--algorithm", "adaptive", "--min-step", "1e-11", "--tolerance", "1e-300")


@case("extrapolate-lead-arabic-indic-digits", "--extrapolate", "ASCII digits", "'G.u=1@١.٥'")
def _(ws):
    return ws.run(ws.system(), "--extrapolate", "G.u=1@١.٥")


@case("extrapolate-order-with-underscore", "--extrapolate", "ASCII digits", "'G.u=1@1_0'")
def _(ws):
    return ws.run(ws.system(), "--extrapolate", "G.u=1@1_0")


# -- what a modelDescription may not say, decided (issue 27) ------------------------------------
def _gain_description(ws: Workspace, old: str, new: str) -> list[str]:
    text = changed(ws.model_description("Gain"), old, new)
    return _with_fmu(ws, "Gain", ws.fmu("Gain", {"modelDescription.xml": text.encode()}))


@case("fmu-min-above-max", "Gain.fmu!modelDescription.xml", "variable 'k': its min 5 is above its max 1")
def _(ws):
    return _gain_description(
        ws, '<Real start="-1" unit="1/s"/>', '<Real start="-1" unit="1/s" min="5" max="1"/>'
    )


@case("fmu-structure-index-missing", "Gain.fmu", "a ModelStructure index refers to no variable")
def _(ws):
    return _gain_description(
        ws, '<Unknown index="2" dependencies=""/>', '<Unknown index="99" dependencies=""/>'
    )


@case("ssv-value-of-200000-digits", "I.ssv", "characters left out")
def _(ws):
    return _ssv(ws, '<ssv:Real value="1"/>', f'<ssv:Real value="{"1" * 200_000}"/>')


# -- --replace-map FILE as untrusted input ------------------------------------------------------
def _replace_map(ws: Workspace, path: Path | str) -> list[str]:
    return ws.run(ws.system(), "--replace", "G=Gain.fmu", "--replace-map", str(path))


@case("replace-map-json-nested-deep", "--replace-map", "deep.json", "not JSON: nested too deeply")
def _(ws):
    return _replace_map(ws, ws.write(ws.root / "deep.json", "[" * 100_000))


@case("replace-map-json-a-list", "--replace-map", "list.json", "expected {")
def _(ws):
    return _replace_map(ws, ws.write(ws.root / "list.json", '[["k", "gain"]]'))


@case("replace-map-device", "--replace-map /dev/zero", "not a regular file")
def _(ws):
    return _replace_map(ws, "/dev/zero")


@case("replace-map-fifo", "--replace-map", "map.fifo", "not a regular file")
def _(ws):
    return _replace_map(ws, _fifo(ws, "map.fifo"))


@case("replace-map-too-large", "--replace-map", "big.txt", "larger than 1 MiB")
def _(ws):
    return _replace_map(ws, ws.write(ws.root / "big.txt", "# padding\n" * 110_000))


# -- limits and settings given twice or crossed -------------------------------------------------
@case("envelope-given-twice", "--envelope altitude_band", "given twice")
def _(ws):
    return ws.run(ws.system(), "--envelope", "altitude_band=3", "--envelope", "altitude_band=4")


@case("envelope-omega-min-above-max", "--envelope", "omega_min 20 rad/s is not below omega_max 5 rad/s")
def _(ws):
    return ws.run(ws.system(), "--envelope", "omega_max=5", "--envelope", "omega_min=20")


@case("set-given-twice-differently", "--set G.k", "given twice, as '-2' and '-3'")
def _(ws):
    return ws.run(ws.system(), "--set", "G.k=-2", "--set", "G.k=-3")
