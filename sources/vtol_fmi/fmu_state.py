"""FMU state of a vtol-cosim FMU: a deep copy of everything that evolves, and its bytes.

pythonfmu's default state holds only the registered variables, JSON-encoded; our FMUs also carry
their physics cores (integrator state, controller integrators and filters, Dryden filter states and
random generators, release latches). A state here is a deep copy of the instance's attributes less
its structure (pythonfmu's variable registry and log queue, our accessor caches), so an attribute a
wrapper or core adds later is captured without being listed.

Serialised bytes are a pickle behind a header naming the FMU class and the vtol_fmi version.
Loading them goes through an unpickler that builds only the classes a state can hold (our own
packages', numpy's arrays and generators, a few builtins): bytes from anywhere else cannot run code.
pickle rather than JSON because a state holds numpy generators and nested dataclasses that JSON
would need a hand-written codec for.
"""

from __future__ import annotations

import copy
import io
import pickle
from dataclasses import dataclass
from typing import Any

STATE_FORMAT = 1
_OUR_PACKAGES = ("vtol_physics", "vtol_fmi", "vtol_fmus")
# Everything else a state of ours can need, found by pickling real states (tests/fmi/test_fmu_state.py).
_ALLOWED_GLOBALS = frozenset(
    {
        ("builtins", "complex"),
        ("builtins", "frozenset"),
        ("builtins", "set"),
        ("builtins", "slice"),
        ("collections", "OrderedDict"),
        ("copyreg", "_reconstructor"),
        ("builtins", "object"),
        ("numpy", "dtype"),
        ("numpy", "ndarray"),
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy._core.multiarray", "scalar"),
        ("numpy.core.numeric", "_frombuffer"),
        ("numpy._core.numeric", "_frombuffer"),
        ("numpy.random._pickle", "__generator_ctor"),
        ("numpy.random._pickle", "__bit_generator_ctor"),
        ("numpy.random._pickle", "__randomstate_ctor"),
        ("numpy.random._pcg64", "PCG64"),
        ("numpy.random._generator", "Generator"),
        ("numpy.random.bit_generator", "SeedSequence"),
        ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
    }
)


@dataclass(frozen=True)
class InvalidState:
    """What deserialising unusable bytes gives: `_set_fmu_state` reports `reason` as an error.

    pythonfmu calls `_fmu_state_from_bytes` on the class, with no instance to log to, and an
    exception escaping it would corrupt the host process (see `VtolSlave`), so the failure travels
    inside the state.
    """

    reason: str


def snapshot(instance: Any, structure: frozenset[str]) -> dict[str, Any]:
    """A deep copy of the instance's attributes less `structure` (one copy: shared objects stay shared)."""
    return copy.deepcopy({k: v for k, v in vars(instance).items() if k not in structure})


def restore(instance: Any, state: dict[str, Any]) -> None:
    """Put a snapshot back; the snapshot stays usable for another restore."""
    vars(instance).update(copy.deepcopy(state))


def to_bytes(owner: str, version: str, state: dict[str, Any]) -> bytes:
    """The serialised state: same state, same bytes."""
    return pickle.dumps((STATE_FORMAT, owner, version, state), protocol=pickle.HIGHEST_PROTOCOL)


def from_bytes(owner: str, version: str, data: bytes) -> dict[str, Any] | InvalidState:
    """The state in `data`, or an `InvalidState` saying why it cannot be this FMU's."""
    try:
        loaded = _RestrictedUnpickler(io.BytesIO(data)).load()
    except Exception as error:  # noqa: BLE001 - any unreadable input is reported, never raised
        return InvalidState(f"the serialised FMU state is not readable ({type(error).__name__}: {error})")
    if not (isinstance(loaded, tuple) and len(loaded) == 4 and loaded[0] == STATE_FORMAT):
        return InvalidState("the serialised FMU state is not one of vtol-cosim's")
    _, state_owner, state_version, state = loaded
    if state_owner != owner:
        return InvalidState(f"the serialised FMU state is of {state_owner}, not {owner}")
    if state_version != version:
        return InvalidState(f"the serialised FMU state is from vtol_fmi {state_version}, this is {version}")
    return state


class _RestrictedUnpickler(pickle.Unpickler):
    """Builds only our packages' classes and the few numpy/builtin names a state holds."""

    def find_class(self, module: str, name: str) -> Any:
        if module.split(".")[0] in _OUR_PACKAGES:
            found = super().find_class(module, name)
            if isinstance(found, type):
                return found
        elif (module, name) in _ALLOWED_GLOBALS:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not allowed in an FMU state")
