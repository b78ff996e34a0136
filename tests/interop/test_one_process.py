"""Several pythonfmu FMUs in one process (issue 6): one interpreter and one module cache for all.

Instances of one FMU keep their state on their own Python objects, so they are independent; FMUs
whose modules share a name are not: pythonfmu imports a module by name through `sys.modules`, so
the first FMU loaded decides what every later namesake runs. Each case runs in a fresh
interpreter so that the load order is the one written here.
"""

from __future__ import annotations

import json
import math
import textwrap

from interop_fmus import toy_ssp
from interop_fmus.fixtures import run_python

LOAD_WITH_FMPY = textwrap.dedent("""
    import json, sys
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    def load(path, name, **parameters):
        md = read_model_description(path)
        slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), instanceName=name,
                          modelIdentifier=md.coSimulation.modelIdentifier)
        refs = {v.name: v.valueReference for v in md.modelVariables}
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        for key, value in parameters.items():
            slave.setReal([refs[key]], [value])
        slave.exitInitializationMode()
        return slave, refs
""")


def fresh(code: str) -> dict:
    done = run_python(LOAD_WITH_FMPY + textwrap.dedent(code))
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_two_instances_of_one_fmu_with_different_parameters_are_independent(toys):
    """Two oscillators of the same FMU, omega 1 and 3 rad/s, stepped in lock-step for 1 s: each
    follows its own x0 cos(omega t) (1e-12 m), so no state is shared between instances."""
    out = fresh(f"""
        a, ra = load({str(toys["InteropOscillator"])!r}, "a", omega=1.0, x0=2.0)
        b, rb = load({str(toys["InteropOscillator"])!r}, "b", omega=3.0, x0=-1.0)
        for n in range(100):
            a.doStep(n * 0.01, 0.01)
            b.doStep(n * 0.01, 0.01)
        print(json.dumps([a.getReal([ra["x"]])[0], b.getReal([rb["x"]])[0]]))
    """)
    assert math.isclose(out[0], 2.0 * math.cos(1.0), abs_tol=1e-12)
    assert math.isclose(out[1], -1.0 * math.cos(3.0), abs_tol=1e-12)


def test_two_instances_of_one_fmu_in_libcosim_are_independent(toys, tmp_path):
    """The same through an SSP: two components with one source FMU (libcosim unpacks it once and
    loads its binary once) and their own .ssv give their own trajectories (1e-12 m)."""
    from vtol_cosim.interop import run_with_libcosim

    twin = toy_ssp.SSD.replace(
        "</ssd:Elements>",
        '<ssd:Component name="Oscillator2" source="resources/InteropOscillator.fmu"><ssd:Connectors>'
        '<ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector></ssd:Connectors>'
        '<ssd:ParameterBindings><ssd:ParameterBinding source="resources/oscillator2.ssv"/>'
        "</ssd:ParameterBindings></ssd:Component></ssd:Elements>",
    )
    ssp = toy_ssp.write_ssp(
        tmp_path / "twins.ssp",
        toys,
        twin,
        {"resources/oscillator2.ssv": toy_ssp.ssv("oscillator2", omega=5.0, x0=-2.0)},
    )
    frame = run_with_libcosim(ssp, None, 1.0)
    assert math.isclose(
        frame["Oscillator.x"].iloc[-1], toy_ssp.X0_OSC * math.cos(toy_ssp.OMEGA), abs_tol=1e-12
    )
    assert math.isclose(frame["Oscillator2.x"].iloc[-1], -2.0 * math.cos(5.0), abs_tol=1e-12)


def test_different_fmus_sharing_identical_packages_work_together(toys):
    """All three chain toys bundle the same vtol_fmi and pythonfmu; loaded into one process they
    share one cached copy of each, and each FMU still runs its own class (y = k u + bias)."""
    out = fresh(f"""
        osc, ro = load({str(toys["InteropOscillator"])!r}, "osc", omega=2.0, x0=3.0)
        gain, rg = load({str(toys["InteropGain"])!r}, "gain", k=0.5)
        integ, ri = load({str(toys["InteropIntegrator"])!r}, "integ", x0=1.0)
        gain.setReal([rg["u"]], [4.0]); integ.setReal([ri["u"]], [2.0])
        for s in (osc, gain, integ):
            s.doStep(0.0, 0.5)
        import vtol_fmi
        print(json.dumps([osc.getReal([ro["x"]])[0], gain.getReal([rg["y"]])[0], integ.getReal([ri["x"]])[0],
                          vtol_fmi.__file__]))
    """)
    assert math.isclose(out[0], 3.0 * math.cos(1.0), abs_tol=1e-12)
    assert out[1] == 2.0 and out[2] == 2.0
    assert "InteropOscillator" in out[3] or "resources" in out[3]


def test_second_fmu_with_the_same_module_name_fails_to_instantiate(toys):
    """TwinA.fmu and TwinB.fmu both have `interop_twin.py` as their module: after TwinA, the import of
    TwinB's module returns TwinA's from the cache, which has no class TwinB, and fmi2Instantiate
    fails. Alone, in its own process, TwinB works."""
    out = fresh(f"""
        a, ra = load({str(toys["TwinA"])!r}, "a")
        try:
            load({str(toys["TwinB"])!r}, "b")
            print(json.dumps("instantiated"))
        except Exception as error:
            print(json.dumps(type(error).__name__ + ": " + str(error)))
    """)
    assert out == "Exception: Failed to instantiate model"
    alone = fresh(f"""
        b, rb = load({str(toys["TwinB"])!r}, "b")
        print(json.dumps(b.getReal([rb["y"]])[0]))
    """)
    assert alone == 2.0


def test_a_shared_helper_module_name_silently_runs_the_first_fmus_code(toys):
    """CoreUserA and CoreUserB have unique modules but each bundles its own `twin_core` (SCALE 1 and
    2). Loaded together, B gets A's cached `twin_core`: y = 1, not 2, and nothing reports it.
    This is why every FMU of the project must bundle the *same* vtol_physics and vtol_fmi."""
    together = fresh(f"""
        a, ra = load({str(toys["CoreUserA"])!r}, "a")
        b, rb = load({str(toys["CoreUserB"])!r}, "b")
        print(json.dumps([a.getReal([ra["y"]])[0], b.getReal([rb["y"]])[0]]))
    """)
    assert together == [1.0, 1.0]
    alone = fresh(f"""
        b, rb = load({str(toys["CoreUserB"])!r}, "b")
        print(json.dumps(b.getReal([rb["y"]])[0]))
    """)
    assert alone == 2.0


def test_whoever_imports_vtol_fmi_first_decides_which_copy_every_fmu_uses(toys):
    """In a host that imported the project first (our orchestrator, this test session) the FMUs
    run the installed vtol_fmi, not their bundled copy; in a foreign host the first FMU's copy
    serves all later FMUs. Either way the bundled copy must equal the installed source."""
    project_first = fresh(f"""
        import vtol_fmi
        osc, ro = load({str(toys["InteropOscillator"])!r}, "osc", omega=1.0, x0=1.0)
        print(json.dumps(sys.modules["vtol_fmi"].__file__))
    """)
    assert project_first.endswith("sources/vtol_fmi/__init__.py")
    fmu_first = fresh(f"""
        osc, ro = load({str(toys["InteropOscillator"])!r}, "osc", omega=1.0, x0=1.0)
        gain, rg = load({str(toys["InteropGain"])!r}, "gain")
        print(json.dumps(sys.modules["vtol_fmi"].__file__))
    """)
    assert "/resources/vtol_fmi/__init__.py" in fmu_first and "/sources/vtol_fmi/" not in fmu_first
