"""Build the failing toy FMUs: `Faulty` (pythonfmu, VtolSlave) and `CFault` (C, compiled with gcc)."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy
from pythonfmu.builder import FmuBuilder
from vtol_cosim.build.fmus import BUNDLED_PACKAGES

HERE = Path(__file__).resolve().parent
HAVE_GCC = shutil.which("gcc") is not None

CFAULT_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CFault" guid="{5c0d9a1e-cfa0-4000-8000-000000000001}"
    description="Toy FMU in C that fails on purpose" generationTool="vtol-cosim tests"
    variableNamingConvention="flat">
  <CoSimulation modelIdentifier="CFault" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit><Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit></UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous"
        description="the time at the end of the last step"><Real unit="s"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"
        description="an input, only so that the toy can be connected"><Real unit="m/s" start="0"/></ScalarVariable>
    <ScalarVariable name="t_fail" valueReference="2" causality="parameter" variability="fixed"
        description="the first step starting at or after it fails"><Real unit="s" start="1e300"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="3" causality="parameter" variability="fixed"
        description="1 doStep error, 2 discard, 3 fatal, 4 GetReal error, 5 NaN, 6 init error, 7 sleep 30 s, 8 exit(0), 9 exit(7) in a thread, 10 _exit(0), 11 an exit handler calling _exit(0), then an error">
      <Integer start="0" min="0" max="11"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="1"/></InitialUnknowns></ModelStructure>
</fmiModelDescription>
"""


def build_faulty(dest_dir: Path) -> Path:
    """`dest_dir/Faulty.fmu` from toy_faulty.py."""
    return Path(
        FmuBuilder.build_FMU(
            HERE / "toy_faulty.py", dest=dest_dir / "Faulty.fmu", project_files=list(BUNDLED_PACKAGES)
        )
    )


def build_c_fmu(
    source: Path,
    description: str,
    dest: Path,
    platform_folder: str = fmpy.platform,
    flags: tuple[str, ...] = (),
    extra: tuple[Path, ...] = (),
) -> Path:
    """`dest` (an .fmu named as the model identifier): `source` (and the `extra` sources) compiled
    with gcc (warnings are errors) beside `description` as its modelDescription.xml."""
    headers = Path(fmpy.__file__).parent / "c-code"
    with tempfile.TemporaryDirectory() as tmp:
        library = Path(tmp) / f"{dest.stem}{fmpy.sharedLibraryExtension}"
        subprocess.run(
            [
                "gcc",
                "-shared",
                "-fPIC",
                "-O1",
                "-Wall",
                "-Wextra",
                "-Wno-unused-parameter",
                "-Werror",
                *flags,
                f"-I{headers}",
                "-o",
                str(library),
                str(source),
                *map(str, extra),
                "-lm",
                "-lpthread",
            ],
            check=True,
        )
        with zipfile.ZipFile(dest, "w") as zf:
            zf.writestr("modelDescription.xml", description)
            zf.write(library, f"binaries/{platform_folder}/{library.name}")
    return dest


def build_cfault(dest_dir: Path) -> Path:
    """`dest_dir/CFault.fmu`: cfault.c compiled against fmpy's copy of the FMI 2.0 headers."""
    return build_c_fmu(HERE / "cfault.c", CFAULT_DESCRIPTION, dest_dir / "CFault.fmu")


def free_log(path: Path) -> dict[str, list[str]]:
    """What CFault recorded in its CFAULT_LOG file: event -> instance names, in order."""
    events: dict[str, list[str]] = {}
    for line in path.read_text().splitlines() if path.exists() else []:
        what, _, name = line.partition(" ")
        events.setdefault(what, []).append(name)
    return events


def cfault_log_env(path: Path) -> dict[str, str]:
    return {**os.environ, "CFAULT_LOG": str(path)}
