"""Hardened XML parsing for every XML file the master reads (.ssd, .ssv, modelDescription.xml).

lxml with a parser that never loads a DTD, never resolves an entity and never touches the
network; comments and processing instructions are dropped, and libxml2's default limits (no
huge trees) stay on. A document that has a DOCTYPE at all is refused outright, whatever its
encoding: neither SSP nor FMI uses DTDs, so a DOCTYPE can only be a mistake or an attack (XXE,
entity-expansion bombs). The parse itself is safe for such documents (nothing is expanded or
fetched), so the refusal is decided on the parsed tree and does not depend on the byte layout.
"""

from __future__ import annotations

import stat
from pathlib import Path

from lxml import etree

from vtol_cosim.errors import ConfigurationError

MAX_XML_BYTES = 64 * 1024 * 1024


def _parser() -> etree.XMLParser:
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_comments=True,
        remove_pis=True,
    )


def parse_xml_bytes(data: bytes, file: str | Path) -> etree._Element:
    """The root element of an XML document; ConfigurationError naming `file` if it is refused."""
    if len(data) > MAX_XML_BYTES:
        raise ConfigurationError(f"XML file larger than {MAX_XML_BYTES // 2**20} MiB", file=file)
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise ConfigurationError("DTDs and entity declarations are refused", file=file)
    try:
        root = etree.fromstring(data, _parser())
    except etree.XMLSyntaxError as error:
        raise ConfigurationError(f"malformed XML: {error.msg}", file=file) from None
    except (ValueError, LookupError) as error:  # lxml: unknown or mismatched encodings
        raise ConfigurationError(f"malformed XML: {error}", file=file) from None
    if root is None:
        raise ConfigurationError("malformed XML: no root element", file=file)
    if root.getroottree().docinfo.internalDTD is not None:
        raise ConfigurationError("DTDs and entity declarations are refused", file=file)
    return root


def parse_xml(path: Path, shown_as: str | Path | None = None) -> etree._Element:
    """Parse one XML file hardened (see the module docstring); errors name `shown_as` or the path."""
    file = path if shown_as is None else shown_as
    try:
        status = path.stat()
        if not stat.S_ISREG(status.st_mode):
            raise ConfigurationError("not a regular file", file=file)
        if status.st_size > MAX_XML_BYTES:
            raise ConfigurationError(f"XML file larger than {MAX_XML_BYTES // 2**20} MiB", file=file)
        data = path.read_bytes()
    except (OSError, ValueError) as error:
        raise ConfigurationError(
            f"cannot read: {getattr(error, 'strerror', None) or error}", file=file
        ) from None
    return parse_xml_bytes(data, file)
