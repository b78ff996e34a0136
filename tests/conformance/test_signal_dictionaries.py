"""SSP 1.0 signal dictionaries (§5.3.3, §5.5, §8): a dictionary's entries are signals that every
SignalDictionaryReference to it, in its system or any system inside, reaches through connectors
named as the entries."""

from __future__ import annotations

import pytest
from vtol_cosim.errors import ConfigurationError

from .ssp10 import KM, bindings, component, connection, exit_codes, final, inline, routes, system, write

SSB = 'xmlns:ssb="http://ssp-standard.org/SSP1/SystemStructureSignalDictionary"'
SSC = 'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"'
ENTRIES = '<ssb:DictionaryEntry name="position"><ssc:Real unit="km"/></ssb:DictionaryEntry>'
INLINE = (
    '<ssd:SignalDictionaries><ssd:SignalDictionary name="Bus">'
    f'<ssb:SignalDictionary {SSB} version="1.0">{ENTRIES}<ssb:Units>{KM}</ssb:Units></ssb:SignalDictionary>'
    "</ssd:SignalDictionary></ssd:SignalDictionaries>"
)


def reference(name: str, kind: str, dictionary: str = "Bus", entry: str = "position") -> str:
    return (
        f'<ssd:SignalDictionaryReference name="{name}" dictionary="{dictionary}"><ssd:Connectors>'
        f'<ssd:Connector name="{entry}" kind="{kind}"><ssc:Real unit="km"/></ssd:Connector>'
        "</ssd:Connectors></ssd:SignalDictionaryReference>"
    )


SOURCE = component("K", "KilometreIntegrator", bindings(inline({"x0": 20000.0})))


def with_dictionary(root: str, dictionaries: str = INLINE) -> str:
    """`root` (an ssd:System) with its signal dictionaries after its connections, as the XSD orders."""
    return root[: -len("</ssd:System>")] + dictionaries + "</ssd:System>"


def test_a_signal_goes_through_the_dictionary_entry(tmp_path, toy_fmu_dir):
    """K writes entry `position` through reference W, A reads it through reference R: K.x -> A.u,
    20 km (the entry is in km, declared in the dictionary's own units) arriving as 20000 m."""
    elements = SOURCE + reference("W", "input") + reference("R", "output") + component("A", "Adder")
    root = with_dictionary(
        system("root", elements, connection("K.x", "W.position") + connection("R.position", "A.u"))
    )
    folder = write(tmp_path, root, toy_fmu_dir)
    assert routes(folder) == {"K.x -> A.u": (1000.0, 0.0)}
    assert final(folder, "A.y") == 20001.0
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_a_nested_system_reaches_its_parents_dictionary_from_an_ssb_file(tmp_path, toy_fmu_dir):
    """ "the name is first looked up in the system that contains a signal dictionary reference. If
    that lookup yields no match, the lookup is performed on the enclosing system"."""
    ssb = (
        f'<?xml version="1.0" encoding="UTF-8"?><ssb:SignalDictionary {SSB} {SSC} version="1.0">'
        f"{ENTRIES}<ssb:Units>{KM}</ssb:Units></ssb:SignalDictionary>"
    )
    inner = system("S", reference("R", "output") + component("A", "Adder"), connection("R.position", "A.u"))
    root = system("root", SOURCE + reference("W", "input") + inner, connection("W.position", "K.x"))
    root = with_dictionary(
        root,
        '<ssd:SignalDictionaries><ssd:SignalDictionary name="Bus" source="bus.ssb"/>'
        "</ssd:SignalDictionaries>",
    )
    folder = write(tmp_path, root, toy_fmu_dir, files={"bus.ssb": ssb})
    assert routes(folder) == {"K.x -> S.A.u": (1000.0, 0.0)}
    assert final(folder, "S.A.y") == 20001.0
    assert exit_codes(folder, tmp_path / "out") == (0, 0)  # bus.ssb valid against the SSB schema


def test_a_reference_to_no_dictionary_is_refused(tmp_path, toy_fmu_dir):
    """ "It is an error if no matching signal dictionary is found"."""
    root = with_dictionary(system("root", SOURCE + reference("W", "input", dictionary="Other")))
    with pytest.raises(ConfigurationError, match="no signal dictionary 'Other' in this system or around it"):
        routes(write(tmp_path, root, toy_fmu_dir))


def test_a_reference_connector_that_is_no_entry_is_refused(tmp_path, toy_fmu_dir):
    """Connectors of a reference "MUST reference signal dictionary entries"."""
    root = with_dictionary(system("root", SOURCE + reference("W", "input", entry="speed")))
    with pytest.raises(ConfigurationError, match="signal dictionary 'Bus' has no entry 'speed'"):
        routes(write(tmp_path, root, toy_fmu_dir))
