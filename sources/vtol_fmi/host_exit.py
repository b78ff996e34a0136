"""Keep pythonfmu's binary from corrupting its host's heap when the host exits.

pythonfmu 0.7's and pythonfmu3 0.3.4's Linux binary keeps a static `std::shared_ptr<PyState>
pyState`. At `exit` the C++ static destructor frees the PyState block, and then the library's ELF
destructor `onLibraryUnload` resets `pyState` again, writing into the freed block: glibc aborts
the host after its work is done ("corrupted double-linked list", "free(): corrupted unsorted
chunks") now and then in Python hosts, every time in a small C host (docs/interop.md, section 4).

The way around, from inside the FMU so that every host gets it: the first instantiation in a
library registers the library's own exported reset, `finalizePythonInterpreter`, as an exit
handler. `exit` runs handlers in the reverse order of registration, and the static destructor was
registered when the library was loaded, so the reset runs first, with everything alive: it
destroys the PyState the way unloading the library would (in a C host, finalising the interpreter
the binary started), and leaves an empty `pyState` for the two destructors after it. The library is
pinned in memory (RTLD_NODELETE) so that the handler cannot outlive its code; the first pythonfmu
library of a process is pinned anyway (its STB_GNU_UNIQUE symbols make it NODELETE).
"""

from __future__ import annotations

import _ctypes
import ctypes
import os
import sys
from pathlib import Path

RESET = "finalizePythonInterpreter"
_guarded: set[str] = set()  # libraries whose reset is registered, in this process


def reset_binary_state_at_exit(resources: str | None, model_identifier: str) -> None:
    """Register the reset of this FMU's loaded Linux binary (`binaries/<platform>/<id>.so` next to
    `resources`) as an exit handler, once per library; nothing on other systems, when the binary
    is elsewhere or exports no reset (a Windows DLL destroys its statics in the right order)."""
    if not sys.platform.startswith("linux") or resources is None:
        return
    for library in sorted(Path(resources).parent.glob(f"binaries/*/{model_identifier}.so")):
        path = str(library)
        if path in _guarded or not _exports_reset(path):
            continue
        pinned = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NODELETE | os.RTLD_NOW)
        reset = ctypes.cast(getattr(pinned, RESET), ctypes.c_void_p)
        ctypes.CDLL(None).__cxa_atexit(reset, None, None)
        _ctypes.dlclose(pinned._handle)  # the library stays: NODELETE outlasts the reference
        _guarded.add(path)


def _exports_reset(path: str) -> bool:
    """Whether the library at `path` is loaded in this process (RTLD_NOLOAD opens nothing new) and
    exports the reset."""
    try:
        binary = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
    except OSError:
        return False
    try:
        return hasattr(binary, RESET)
    finally:
        _ctypes.dlclose(binary._handle)
