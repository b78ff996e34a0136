"""SSP files: the reader, hardened XML, safe archives, the XSD schemas and their cache."""
