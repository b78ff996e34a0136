"""Keep pythonfmu's binary from corrupting its host's heap when the host exits.

pythonfmu 0.7's and pythonfmu3 0.3.4's Linux binary keeps a static `std::shared_ptr<PyState>
pyState`. At `exit` the C++ static destructor frees the PyState block, and then the library's ELF
destructor `onLibraryUnload` resets `pyState` again, writing into the freed block: glibc aborts
the host after its work is done ("corrupted double-linked list", "free(): corrupted unsorted
chunks") now and then in Python hosts, every time in a small C host (docs/interop.md, section 4).
The way around, from inside the FMU so that every host gets it, uses the library's exported
reset, `finalizePythonInterpreter`, in one of two ways:

- In a host that is a Python program (fmpy, libcosimpy, PyFMI, our master), the PyState only
  exists to be destroyed: the binary found an interpreter and made none. Each instantiation resets
  it at once, while everything is alive, so the exit finds nothing to destroy twice.
- In a host whose interpreter the binary started (a C or C++ tool), the PyState owns that
  interpreter and must live until the end. The first instantiation registers the reset as an exit
  handler: `exit` runs handlers in the reverse order of registration, and the static destructor
  was registered when the library was loaded, so the reset runs first, finalising the interpreter
  as unloading the library would, and the two destructors after it find an empty `pyState`. The
  library is pinned (RTLD_NODELETE) so that the handler cannot outlive its code; such a host
  cannot unload it and load it again anyway (numpy does not survive a second interpreter).
"""

from __future__ import annotations

import _ctypes
import ctypes
import os
import sys
from pathlib import Path

RESET = "finalizePythonInterpreter"
_registered: set[str] = set()  # libraries whose reset is an exit handler already


def keep_exit_from_freed_memory(resources: str | None, model_identifier: str) -> None:
    """Apply the way around (module docstring) to this FMU's loaded Linux binary,
    `binaries/<platform>/<model_identifier>.so` next to `resources`; nothing on other systems,
    when the binary is elsewhere or exports no reset (a Windows DLL destroys its statics in the
    right order)."""
    if not sys.platform.startswith("linux") or resources is None:
        return
    in_python_program = host_is_a_python_program()
    for library in sorted(Path(resources).parent.glob(f"binaries/*/{model_identifier}.so")):
        path = str(library)
        if not in_python_program and path in _registered:
            continue
        try:  # RTLD_NOLOAD: only a library this process has loaded; nothing new is opened
            binary = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NOW)
        except OSError:
            continue
        if in_python_program:
            reset_interpreter_state(binary)
        elif hasattr(binary, RESET):
            _reset_at_exit(path, binary)
        _ctypes.dlclose(binary._handle)  # give back the reference the look took


def _reset_at_exit(path: str, binary: ctypes.CDLL) -> None:
    """Pin the library (RTLD_NODELETE outlasts the reference) and register its reset at exit."""
    pinned = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_NODELETE | os.RTLD_NOW)
    _ctypes.dlclose(pinned._handle)
    ctypes.CDLL(None).__cxa_atexit(ctypes.cast(getattr(binary, RESET), ctypes.c_void_p), None, None)
    _registered.add(path)


def host_is_a_python_program() -> bool:
    """Whether this interpreter runs as a program (python, fmpy ...), not embedded: pythonfmu's
    `Py_Initialize()` leaves `sys.orig_argv` empty."""
    return bool(getattr(sys, "orig_argv", None))


def reset_interpreter_state(binary: ctypes.CDLL) -> None:
    """Empty a loaded pythonfmu library's static PyState now; nothing if it exports no reset. Safe
    in a Python program only (module docstring); our master does it for every pythonfmu FMU."""
    reset = getattr(binary, RESET, None)
    if reset is not None:
        reset.argtypes, reset.restype = (), None
        reset()
