"""Twins of OMSimulator's testsuite FMUs addP, addI and P (import_export_parameters1-3), with the same
variables and start values: y = k1 u1 + k2 u2 (+ k3 u3), or y = k u, from the inputs at the step's
start. Their binaries are OMSimulator's builds; these are pythonfmu scripts written from `SOURCE`
(one class per script, as pythonfmu builds them)."""

from __future__ import annotations

BLOCKS = {"AddP": ("u1", "u2"), "AddI": ("u1", "u2", "u3"), "P": ("u",)}

SOURCE = '''"""{name}: y = sum of the gains times the inputs {inputs}."""

from pythonfmu import Fmi2Causality as C, Fmi2Slave, Fmi2Variability as V, Real

INPUTS = {inputs!r}
GAINS = {gains!r}


class {name}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        for name in INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=C.input, variability=V.continuous))
        self.register_variable(Real("y", causality=C.output, variability=V.continuous))
        for name in GAINS:
            setattr(self, name, 1.0)
            self.register_variable(Real(name, causality=C.parameter, variability=V.fixed))

    def exit_initialization_mode(self):
        self.y = sum(getattr(self, k) * getattr(self, u) for k, u in zip(GAINS, INPUTS))

    def do_step(self, current_time, step_size):
        self.exit_initialization_mode()
        return True
'''


def source(name: str) -> str:
    """The pythonfmu script of block `name`: its inputs, and gains k1... (P: k)."""
    inputs = BLOCKS[name]
    gains = ("k",) if inputs == ("u",) else tuple(f"k{n + 1}" for n in range(len(inputs)))
    return SOURCE.format(name=name, inputs=inputs, gains=gains)
