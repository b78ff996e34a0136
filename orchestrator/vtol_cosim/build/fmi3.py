"""Build the FMI 3.0 versions of the project's FMUs with pythonfmu3, from the FMI 2.0 wrappers.

Each wrapper `sources/vtol_fmus/vtol_<name>.py` holds `<Id>Model`, the FMU's variables and
behaviour, and `<Id>`, its FMI 2.0 class. The FMI 3.0 FMU's script is written here, at build time,
from one template: a class `<Id>(Vtol3Slave, <Id>Model, Fmi3Slave)` and nothing else, so no FMU is
described twice. Its module is `vtol3_<name>`, distinct from the FMI 2.0 script's, because a host
process shares one interpreter between every pythonfmu and pythonfmu3 FMU it loads.

The FMU bundles `vtol_fmi3`, `vtol_fmus` (the wrapper it imports), `vtol_fmi`, `vtol_physics` and
pythonfmu's Python files (the wrapper also defines the FMI 2.0 class); pythonfmu3 adds its own.
"""

from __future__ import annotations

import importlib
import inspect
import shutil
import tempfile
from pathlib import Path

import pythonfmu

from vtol_cosim.build.fmus import (
    BUILD_FORMAT,
    HOST_REQUIREMENTS,
    FmuSource,
    install_fmu,
    package_dir,
)
from vtol_cosim.build.reproducible import content_key, folder_parts
from vtol_cosim.paths import bundled_packages, fmi3_package, wrapper_dir

SCRIPT = '''"""{name} as an FMI 3.0 co-simulation FMU, written by `vtol-cosim build --fmi-version 3`.

Variables and behaviour: `{name}Model` in vtol_fmus/{module}.py, as in the FMI 2.0 FMU.
"""
from pythonfmu3 import Fmi3Slave
from vtol_fmi3 import Vtol3Slave
from vtol_fmus.{module} import {name}Model


class {name}(Vtol3Slave, {name}Model, Fmi3Slave):
    """{name}, FMI 3.0 (pythonfmu3 finds this class by `Fmi3Slave` among its bases)."""
'''
# As the FMI 2.0 FMUs (pythonfmu3 0.3.4 would write canHandleVariableCommunicationStepSize="false").
OPTIONS = {
    "canHandleVariableCommunicationStepSize": True,
    "canGetAndSetFMUState": True,
    "canSerializeFMUState": True,
}


def script_module(source: FmuSource) -> str:
    """`vtol_payload_release.py` -> `vtol3_payload_release`: the FMI 3.0 script's module name."""
    return "vtol3_" + source.script.stem.removeprefix("vtol_")


def check_model(source: FmuSource) -> None:
    """Fail early, with the file named, unless the wrapper defines `<Id>Model(FmuModel)`."""
    from vtol_fmi import FmuModel

    module = importlib.import_module(f"vtol_fmus.{source.script.stem}")
    cls = getattr(module, f"{source.model_identifier}Model", None)
    if not (inspect.isclass(cls) and issubclass(cls, FmuModel)):
        raise RuntimeError(
            f"{source.script}: must define class {source.model_identifier}Model(FmuModel) for the FMI 3.0 FMU"
        )


def fmu3_key(source: FmuSource) -> str:
    """The content key of the FMI 3.0 FMU of `source` (build/reproducible.py): its script, options
    and every file bundled, pythonfmu3's own included."""
    script = SCRIPT.format(name=source.model_identifier, module=source.script.stem)
    folders = [*bundled_packages(), fmi3_package(), wrapper_dir()]
    return content_key(
        [
            ("format", f"{BUILD_FORMAT} 3 {source.model_identifier} {sorted(OPTIONS.items())}".encode()),
            ("script", script.encode()),
            ("requirements.txt", HOST_REQUIREMENTS.encode()),
            *(part for folder in folders for part in folder_parts(folder.name, folder)),
            *folder_parts("pythonfmu", package_dir("pythonfmu")),
            *folder_parts("pythonfmu3", package_dir("pythonfmu3")),
        ]
    )


def build_fmu3(source: FmuSource, dest_dir: Path) -> Path:
    """Build one FMI 3.0 FMU into `dest_dir/<Id>.fmu` and return its path."""
    from pythonfmu3 import FmuBuilder

    check_model(source)
    dest_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="vtol_build3_") as tmp:
        work = Path(tmp)
        script = work / f"{script_module(source)}.py"
        script.write_text(SCRIPT.format(name=source.model_identifier, module=source.script.stem))
        requirements = work / "requirements.txt"
        requirements.write_text(HOST_REQUIREMENTS)
        fmi2_library = work / "pythonfmu"
        fmi2_library.mkdir()
        for module in Path(pythonfmu.__file__).parent.glob("*.py"):
            shutil.copy2(module, fmi2_library)
        bundled = [*bundled_packages(), fmi3_package(), wrapper_dir(), fmi2_library, requirements]
        built = FmuBuilder.build_FMU(script, dest=work / "out", project_files=bundled, **OPTIONS)
        return install_fmu(Path(built), dest_dir / f"{source.model_identifier}.fmu", fmu3_key(source))
