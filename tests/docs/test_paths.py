"""Every module the docs and the README name exists: each dotted `vtol_cosim.` path imports (a
module, or a name in one), and each file named `x.py` or `dir/x.py` is a file of the project."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
TEXT = {page.relative_to(ROOT).as_posix(): page.read_text(encoding="utf-8") for page in PAGES}
DOTTED = re.compile(r"\bvtol_cosim(?:\.[A-Za-z_]\w*)+")
FILE = re.compile(r"(?<![\w./-])((?:[\w-]+/)*\w+\.py)\b")
PROJECT_FILES = [
    p.relative_to(ROOT).as_posix()
    for folder in ("orchestrator", "sources", "benchmarks", "tests")
    for p in (ROOT / folder).rglob("*.py")
]


# Packages of the wheel that an editable install does not make importable (the data package).
# (tomllib would read pyproject.toml, but it is Python 3.11's and we support 3.10.)
_LISTED = re.search(r"\npackages = \[(.*?)\]", (ROOT / "pyproject.toml").read_text(), re.S).group(1)
WHEEL_PACKAGES = set(re.findall(r'"([\w.]+)"', _LISTED))


def named(pattern: re.Pattern) -> list[tuple[str, str]]:
    return sorted({(page, m.group(0)) for page, text in TEXT.items() for m in pattern.finditer(text)})


def resolve(dotted: str) -> object:
    """The module, or the object in the longest importable module prefix, that `dotted` names."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            found: object = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for name in parts[cut:]:
            found = getattr(found, name)
        return found
    raise ModuleNotFoundError(dotted)


def test_the_docs_name_modules_at_all():
    """The scans below find what they look for (a pattern that matched nothing would pass anything)."""
    assert len(named(DOTTED)) >= 10 and len(named(FILE)) >= 30


@pytest.mark.parametrize(("page", "dotted"), named(DOTTED))
def test_every_dotted_vtol_cosim_path_imports(page, dotted):
    if dotted in WHEEL_PACKAGES:
        return
    try:
        resolve(dotted)
    except (ImportError, AttributeError) as error:
        pytest.fail(f"{page} names {dotted}: {error}")


@pytest.mark.parametrize(("page", "name"), named(FILE))
def test_every_python_file_named_exists(page, name):
    assert any(f == name or f.endswith("/" + name) for f in PROJECT_FILES), f"{page} names {name}"
