"""`python -I -m vtol_cosim.build.isolated DEST FMI_VERSION NAME...`: build FMUs in a fresh interpreter.

build/fmus.py runs this when the calling interpreter's import path would find FMU source packages
other than the installation's own (a PYTHONPATH shadow, issue 27): `-I` reads no PYTHONPATH and
not the current folder. It prints the path of each FMU built, one a line; if even here the
packages are not the installation's own, it refuses (exit 1, the reason on stderr).
"""

from __future__ import annotations

import sys
from pathlib import Path

from vtol_cosim.build.fmus import build_all, imports_own_sources
from vtol_cosim.paths import own_packages


def main(argv: list[str]) -> int:
    dest, version, *names = argv
    if not imports_own_sources():
        folders = ", ".join(f"{name} in {folder}" for name, folder in own_packages().items())
        print(
            f"the FMU sources this interpreter imports are not the installation's own ({folders})",
            file=sys.stderr,
        )
        return 1
    for path in build_all(Path(dest), names, int(version)):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
