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
leaves nothing for the exit sequence to destroy twice. Our own FMUs do it themselves, in any host
(vtol_fmi/host_exit.py, whose `reset_interpreter_state` this uses); the master does it for every
FMU made by pythonfmu, other people's too.
"""

from __future__ import annotations

from vtol_fmi.host_exit import reset_interpreter_state

__all__ = ["made_by_pythonfmu", "reset_interpreter_state"]


def made_by_pythonfmu(generation_tool: str | None) -> bool:
    """Whether a modelDescription's generationTool is pythonfmu or pythonfmu3."""
    return (generation_tool or "").startswith("PythonFMU")
