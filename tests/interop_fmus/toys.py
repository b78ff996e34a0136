"""Build the toy FMUs of the interoperability tests with pythonfmu, like `vtol-cosim build` does.

Run as a script (`python toys.py DEST`) so that the builder's imports and `sys.path` edits stay out
of the test process, whose module cache the tests inspect: `build_in_subprocess(dest)` does that.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
VTOL_FMI = HERE.parents[1] / "sources" / "vtol_fmi"
REQUIREMENTS = "numpy>=1.24\n"

# model identifier -> (wrapper script, extra bundled files)
TOYS: dict[str, tuple[Path, tuple[Path, ...]]] = {
    "InteropOscillator": (HERE / "interop_oscillator.py", ()),
    "InteropGain": (HERE / "interop_gain.py", ()),
    "InteropIntegrator": (HERE / "interop_integrator.py", ()),
    "PlainCounter": (HERE / "plain_counter.py", ()),
    "TwinA": (HERE / "twins" / "module_a" / "interop_twin.py", ()),
    "TwinB": (HERE / "twins" / "module_b" / "interop_twin.py", ()),
    "CoreUserA": (
        HERE / "twins" / "core_a" / "interop_core_user_a.py",
        (HERE / "twins" / "core_a" / "twin_core.py",),
    ),
    "CoreUserB": (
        HERE / "twins" / "core_b" / "interop_core_user_b.py",
        (HERE / "twins" / "core_b" / "twin_core.py",),
    ),
}


def build_toys(dest: Path) -> dict[str, Path]:
    """Build every toy into `dest`; returns model identifier -> FMU path.

    pythonfmu's builder imports the script by its stem through the module cache, so two scripts
    of the same name would both yield the first's class: forget each build's modules afterwards.
    """
    from pythonfmu.builder import FmuBuilder

    dest.mkdir(parents=True, exist_ok=True)
    requirements = dest / "requirements.txt"
    requirements.write_text(REQUIREMENTS)
    built = {}
    for name, (script, extras) in TOYS.items():
        before_path = list(sys.path)
        built[name] = Path(
            FmuBuilder.build_FMU(
                script, dest=dest / f"{name}.fmu", project_files=[VTOL_FMI, requirements, *extras]
            )
        )
        for module in (script, *extras):
            sys.modules.pop(module.stem, None)
        sys.path[:] = before_path
    requirements.unlink()
    return built


def build_in_subprocess(dest: Path) -> dict[str, Path]:
    """`build_toys(dest)` in a fresh interpreter; raises with the builder's output on failure."""
    done = subprocess.run(
        [sys.executable, str(Path(__file__)), str(dest)], capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        raise RuntimeError(f"building the toy FMUs failed:\n{done.stdout}\n{done.stderr}")
    return {name: dest / f"{name}.fmu" for name in TOYS}


if __name__ == "__main__":
    for path in build_toys(Path(sys.argv[1])).values():
        print(path)
