"""A hand-written co-simulation master over fmpy's FMU2Slave, call for call the built-in one.

The algorithm is the one crates/maglev-cli/src/master/mod.rs states (and crates/maglev-cli/src/scenarios.rs drives):

1. instantiate plant, then controller; auto-connect by name; fmi2SetupExperiment(0, t_end)
   on both; set the scenario's parameters (shared ones on every FMU that has them, then the
   plant's, then the controller's; each by its type: setReal / setInteger / setBoolean);
   fmi2EnterInitializationMode on both;
2. stimulus at t = 0 (controller.gap_ref, plant.F_track, plant.F_magnet), exchange every
   connection once (get the output, set the input, in connection order),
   fmi2ExitInitializationMode on both;
3. for k = 0 … n: t = k h; for k > 0: stimulus at t, exchange; record a row (the RECORD
   variables, each read with its own get call); for k < n: fmi2DoStep(t, h, true) on plant,
   then controller. Then fmi2Terminate and fmi2FreeInstance.

Note: the module doc of crates/maglev-cli/src/master/mod.rs puts "set parameters" after fmi2SetupExperiment,
while the code (scenarios::build_system, then System::initialize) sets them before it. Both
orders are legal FMI 2.0 (both happen in the Instantiated state) and must give the same
result; the tests run the documented order and check the code's order gives the same
trajectory bit for bit.

The scenarios are run through this master and through `maglev simulate` (the built-in
master); the gap trajectories must agree within 1e-9 m at every communication point.
"""

from __future__ import annotations

import ctypes
import math
import re

import fmpy
import numpy as np
import pytest
from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from conftest import REPO_ROOT
from cosim_helpers import columns_differing, read_csv

# ---- the scenarios, exactly as in crates/maglev-cli/src/scenarios.rs (checked by test_scenarios_match_rust) ----

H = 1e-4  # scenarios::H, the communication step

SCENARIOS = {
    "lift-rigid": {
        "t_end": 2.0,
        "shared": [("track_model", 0.0)],
        "plant": [("gap0", 0.008), ("start_in_equilibrium", 0.0)],
        "controller": [],
        "stimulus": "lift_ramp",
    },
    "lift-elastic": {
        "t_end": 2.0,
        "shared": [("track_model", 1.0), ("k_t", 20000.0)],
        "plant": [("gap0", 0.008), ("start_in_equilibrium", 0.0)],
        "controller": [],
        "stimulus": "lift_ramp",
    },
}


LIFT_RAMP = 0.5  # scenarios::LIFT_RAMP


def smoothstep5(s: float) -> float:
    """scenarios::smoothstep5, the same operations in the same order (same bits)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def lift_ramp(t: float) -> dict:
    """scenarios::lift_ramp: set-point from 8 mm to 5 mm along smoothstep5 over LIFT_RAMP s."""
    return {"gap_ref": 0.008 + (0.005 - 0.008) * smoothstep5(t / LIFT_RAMP), "f_track": 0.0, "f_magnet": 0.0}


STIMULI = {"lift_ramp": lift_ramp}

# scenarios::RECORD
RECORD = [
    "controller.gap_ref",
    "plant.gap",
    "plant.B",
    "controller.B_des",
    "plant.i",
    "controller.u",
    "plant.z_track",
    "plant.v_track",
    "plant.F_em",
    "plant.F_track",
    "controller.z_track_est",
    "controller.v_track_est",
    "plant.contact",
    "controller.a_bias_est",
]

# What auto_connect must produce for plant + controller (outputs sorted by name per slave).
EXPECTED_CONNECTIONS = [
    ("plant.B", "controller.B"),
    ("plant.a_magnet", "controller.a_magnet"),
    ("plant.gap", "controller.gap"),
    ("plant.v_track", "controller.v_track"),
    ("plant.z_track", "controller.z_track"),
    ("controller.u", "plant.u"),
]


def rust_round(x: float) -> int:
    """f64::round (half away from zero), as System::set uses for Integer variables."""
    return int(math.copysign(math.floor(abs(x) + 0.5), x))


class Slave:
    """One FMU2Slave instance with name lookup and typed get/set, like master::Slave."""

    def __init__(self, name: str, path, unzipdir):
        self.name = name
        self.md = fmpy.read_model_description(str(path))
        fmpy.extract(str(path), unzipdir=str(unzipdir))
        self.vars = {}
        for v in self.md.modelVariables:
            if v.type in ("Real", "Integer", "Enumeration", "Boolean"):
                kind = "Integer" if v.type == "Enumeration" else v.type
                role = v.causality if v.causality in ("input", "output") else "other"
                self.vars[v.name] = (v.valueReference, kind, role)
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=str(unzipdir),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.messages = []  # (status, category, message) of every log message
        self._callbacks = None

    def instantiate(self):
        # A logger that keeps the messages (printing them as fmpy's default logger does
        # would hide them in pytest's captured output; the test asserts on them instead).
        def logger(env, instance, status, category, message):
            self.messages.append((status, category.decode(errors="replace"), message.decode(errors="replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        from fmpy.logging import addLoggerProxy  # formats the FMU's printf-style message

        addLoggerProxy(ctypes.byref(cb))
        self._callbacks = cb  # keep the ctypes callbacks alive as long as the instance
        # The built-in master passes loggingOn = true but only shows warnings and errors;
        # here debug logging stays off (no per-call trace through Python), which the
        # standard says changes nothing but the messages. Warnings/errors still arrive.
        self.fmu.instantiate(visible=False, callbacks=cb, loggingOn=False)

    def var(self, name):
        if name not in self.vars:
            raise KeyError(f"slave '{self.name}' has no variable '{name}'")
        return self.vars[name]

    def set(self, name, x):
        vr, kind, _ = self.var(name)
        self.set_vr(vr, kind, x)

    def set_vr(self, vr, kind, x):
        if kind == "Real":
            self.fmu.setReal([vr], [float(x)])
        elif kind == "Integer":
            self.fmu.setInteger([vr], [rust_round(x)])
        else:
            self.fmu.setBoolean([vr], [x != 0.0])

    def get(self, name):
        vr, kind, _ = self.var(name)
        return self.get_vr(vr, kind)

    def get_vr(self, vr, kind):
        if kind == "Real":
            return self.fmu.getReal([vr])[0]
        if kind == "Integer":
            return float(self.fmu.getInteger([vr])[0])
        return float(self.fmu.getBoolean([vr])[0])

    def problems(self):
        """Log messages with status Error (3) or Fatal (4)."""
        return [m for m in self.messages if m[0] >= 3]


def auto_connect(slaves):
    """master::System::auto_connect: per slave in order, its outputs sorted by name (byte
    order, as Rust's String Ord), each to the same-named input of same type of every other
    slave. Returns [(from_slave, vr, kind, to_slave, vr, kind, "a.x", "b.x")]."""
    conns = []
    for i, s in enumerate(slaves):
        outs = sorted((n for n, v in s.vars.items() if v[2] == "output"), key=lambda n: n.encode())
        for name in outs:
            vr, kind, _ = s.vars[name]
            for j, t in enumerate(slaves):
                if i == j:
                    continue
                w = t.vars.get(name)
                if w is not None and w[2] == "input" and w[1] == kind:
                    conns.append((i, vr, kind, j, w[0], w[1], f"{s.name}.{name}", f"{t.name}.{name}"))
    return conns


def run_fmpy_master(scenario: str, plant_fmu, controller_fmu, workdir, params_before_setup=False):
    """Run `scenario` with the algorithm of crates/maglev-cli/src/master/mod.rs. Returns (names, rows, slaves)."""
    sc = SCENARIOS[scenario]
    stim = STIMULI[sc["stimulus"]]
    t0, t_end, h = 0.0, sc["t_end"], H

    slaves = [
        Slave("plant", plant_fmu, workdir / "plant"),
        Slave("controller", controller_fmu, workdir / "controller"),
    ]
    plant, ctrl = slaves
    for s in slaves:
        s.instantiate()
    try:
        conns = auto_connect(slaves)
        by_name = {s.name: s for s in slaves}
        rec = []
        for r in RECORD:
            sname, vname = r.split(".", 1)
            vr, kind, _ = by_name[sname].var(vname)
            rec.append((by_name[sname], vr, kind))

        def set_parameters():
            for k, v in sc["shared"]:
                for s in slaves:
                    if k in s.vars:
                        s.set(k, v)
            for k, v in sc["plant"]:
                plant.set(k, v)
            for k, v in sc["controller"]:
                ctrl.set(k, v)

        def stimulus(t):
            st = stim(t)
            ctrl.set("gap_ref", st["gap_ref"])
            plant.set("F_track", st["f_track"])
            plant.set("F_magnet", st["f_magnet"])

        def exchange():
            for i, vr, kind, j, vr2, kind2, _, _ in conns:
                slaves[j].set_vr(vr2, kind2, slaves[i].get_vr(vr, kind))

        # 1. setup, parameters, initialization mode
        if params_before_setup:
            set_parameters()
        for s in slaves:
            s.fmu.setupExperiment(startTime=t0, stopTime=t_end)
        if not params_before_setup:
            set_parameters()
        for s in slaves:
            s.fmu.enterInitializationMode()
        # 2. stimulus at t0, one exchange, leave initialization mode
        stimulus(t0)
        exchange()
        for s in slaves:
            s.fmu.exitInitializationMode()
        # 3. fixed-step Jacobi loop
        n = round((t_end - t0) / h)
        rows = np.empty((n + 1, len(rec) + 1))
        for k in range(n + 1):
            t = t0 + k * h
            if k > 0:
                stimulus(t)
                exchange()
            rows[k, 0] = t
            for c, (s, vr, kind) in enumerate(rec, start=1):
                rows[k, c] = s.get_vr(vr, kind)
            if k < n:
                for s in slaves:
                    s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h, noSetFMUStatePriorToCurrentPoint=True)
        for s in slaves:
            s.fmu.terminate()
    finally:
        for s in slaves:
            try:
                s.fmu.freeInstance()
            except Exception:  # pragma: no cover - best effort cleanup after a failure
                pass
    return ["time"] + RECORD, rows, slaves



# ---- results, computed once per session ----

_cache = {}


@pytest.fixture(scope="module")
def fmpy_run(plant_fmu, controller_fmu, tmp_path_factory):
    def run(scenario, params_before_setup=False):
        key = (scenario, params_before_setup)
        if key not in _cache:
            wd = tmp_path_factory.mktemp(f"fmpy-{scenario}-{int(params_before_setup)}")
            _cache[key] = run_fmpy_master(scenario, plant_fmu, controller_fmu, wd, params_before_setup)
        return _cache[key]

    return run


# ---- tests ----


def test_scenarios_match_rust_source():
    """The parameters, end times, stimuli, step and RECORD above are those of crates/maglev-cli/src/scenarios.rs."""
    src = (REPO_ROOT / "crates" / "maglev-cli" / "src" / "scenarios.rs").read_text()
    m = re.search(r"pub const H: f64 = ([0-9.eE+-]+);", src)
    assert m and float(m.group(1)) == H

    def pairs(text):
        return [(k, float(v)) for k, v in re.findall(r'\(\s*"(\w+)"\s*,\s*([-0-9.eE+]+)\s*\)', text)]

    for name, sc in SCENARIOS.items():
        m = re.search(r'Scenario\s*\{\s*name:\s*"' + re.escape(name) + r'"(.*?)\n\s*\},', src, re.S)
        assert m, f"scenario {name} not found in crates/maglev-cli/src/scenarios.rs"
        body = m.group(1)
        assert float(re.search(r"t_end:\s*([0-9.eE+-]+)", body).group(1)) == sc["t_end"]
        for field in ("shared", "plant", "controller"):
            text = re.search(field + r":\s*&\[(.*?)\],", body, re.S).group(1)
            assert pairs(text) == sc[field], f"{name}.{field}: crates/maglev-cli/src/scenarios.rs has {pairs(text)}"
        assert re.search(r"stimulus:\s*(\w+)", body).group(1) == sc["stimulus"]
    m = re.search(r"pub const LIFT_RAMP: f64 = ([0-9.eE+-]+);", src)
    assert m and float(m.group(1)) == LIFT_RAMP, "LIFT_RAMP changed in crates/maglev-cli/src/scenarios.rs"
    assert "s * s * s * (10.0 + s * (-15.0 + 6.0 * s))" in src, "smoothstep5 changed in crates/maglev-cli/src/scenarios.rs"
    assert re.search(r"fn lift_ramp\(t: f64\) -> Stimulus \{\s*Stimulus \{ gap_ref: 0\.008 \+ \(0\.005 - 0\.008\) \* smoothstep5\(t / LIFT_RAMP\), \.\.Default::default\(\) \}", src), "lift_ramp changed in crates/maglev-cli/src/scenarios.rs"
    rec = re.search(r"pub const RECORD: &\[&str\] = &\[(.*?)\];", src, re.S).group(1)
    assert re.findall(r'"([\w.]+)"', rec) == RECORD


def test_auto_connect_order(plant_fmu, controller_fmu, tmp_path):
    slaves = [Slave("plant", plant_fmu, tmp_path / "p"), Slave("controller", controller_fmu, tmp_path / "c")]
    got = [(a, b) for *_, a, b in auto_connect(slaves)]
    assert got == EXPECTED_CONNECTIONS


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_fmpy_master_reproduces_builtin_master(scenario, fmpy_run, builtin_master_csv):
    names, rows, slaves = fmpy_run(scenario)
    for s in slaves:
        assert not s.problems(), f"{s.name} logged errors: {s.problems()[:5]}"
    rnames, ref = read_csv(builtin_master_csv(scenario))
    assert rnames == names, f"built-in master records {rnames}, this master {names}"
    assert ref.shape == rows.shape, f"built-in master wrote {ref.shape[0]} rows, this master {rows.shape[0]}"
    n = round(SCENARIOS[scenario]["t_end"] / H)
    assert rows.shape[0] == n + 1
    assert np.array_equal(ref[:, 0], rows[:, 0]), "communication points differ"
    assert rows[-1, 0] == SCENARIOS[scenario]["t_end"]

    g = names.index("plant.gap")
    dg = np.abs(rows[:, g] - ref[:, g])
    k = int(np.argmax(dg))
    assert dg[k] <= 1e-9, f"{scenario}: gap differs by {dg[k]:.3e} m at t = {rows[k, 0]} (fmpy {rows[k, g]}, built-in {ref[k, g]})"

    # Every recorded column: same calls, same binaries, so the same numbers (to rounding
    # in the last place, relative to the column's magnitude).
    bad = columns_differing(names, rows, ref)
    assert not bad, f"{scenario}: " + "; ".join(bad)


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_lift_settles_at_5mm(scenario, fmpy_run):
    """Independently of the Rust master: |gap - 5 mm| < 10 um for t >= 1 s."""
    names, rows, _ = fmpy_run(scenario)
    t = rows[:, 0]
    gap = rows[:, names.index("plant.gap")]
    assert gap[0] == 0.008, "the lift starts from the skids at 8 mm"
    assert np.all(np.isfinite(rows))
    late = t >= 1.0
    err = np.abs(gap[late] - 0.005)
    k = int(np.argmax(err))
    assert err[k] < 10e-6, f"{scenario}: |gap - 5 mm| = {err[k] * 1e6:.3f} um at t = {t[late][k]}"
    # it lifted off: no contact (code 0 = free) after 1 s
    contact = rows[:, names.index("plant.contact")]
    assert np.all(contact[late] == 0)


def test_parameter_order_does_not_matter(fmpy_run):
    """Parameters set before fmi2SetupExperiment (as the Rust code does) or after it (as its
    module doc says) give the same trajectory."""
    _, a, _ = fmpy_run("lift-rigid", params_before_setup=False)
    _, b, _ = fmpy_run("lift-rigid", params_before_setup=True)
    assert np.array_equal(a, b)
