"""A defect of pythonfmu's (0.7) and pythonfmu3's (0.3.4) binary that corrupts the heap at exit, and
our way around it (docs/interop.md, section 4).

Each FMU library keeps a namespace-scope `std::shared_ptr<PyState> pyState`, set by its first
`fmi2Instantiate` (`fmi3InstantiateCoSimulation`) and never reset by freeing an instance. A library
still loaded when the process exits runs two things on it, in this order: the C++ static destructor
(from `exit`'s handlers), which frees the PyState and its reference counts, then the library's ELF
destructor `onLibraryUnload` (from `_dl_fini`), whose `finalizePythonInterpreter` resets the
destroyed `pyState` again and so decrements a count inside the freed block. That block is by then
in one of glibc's free lists, and the count lies where the list's back pointer is: a later unlink
aborts with "corrupted double-linked list", or nothing happens, depending on the heap's layout.
The first pythonfmu library a process loads is always still loaded at exit: its unique C++
symbols (STB_GNU_UNIQUE) make it NODELETE, so fmpy's `freeLibrary` cannot unload it; so is any
library whose instance is never freed (after a fatal status).

The way around: `finalizePythonInterpreter` is exported, and resetting `pyState` while the
library is loaded and the process alive is harmless (the PyState of a Python host only exists
to be destroyed; the next instantiation makes a new one). Calling it after every instantiation
leaves nothing for the exit sequence to destroy twice.
"""

from __future__ import annotations

import ctypes

RESET = "finalizePythonInterpreter"


def made_by_pythonfmu(generation_tool: str | None) -> bool:
    """Whether a modelDescription's generationTool is pythonfmu or pythonfmu3."""
    return (generation_tool or "").startswith("PythonFMU")


def reset_interpreter_state(dll: ctypes.CDLL) -> None:
    """Empty the library's static `pyState` (see the module docstring); nothing if it has none (a
    Windows DLL exports no such function and destroys its statics in the right order)."""
    try:
        reset = getattr(dll, RESET)
    except AttributeError:
        return
    reset.argtypes, reset.restype = (), None
    reset()
