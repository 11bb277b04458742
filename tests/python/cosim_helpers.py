"""Two independent masters for coupled FMU systems, used by the guideway and SSP tests.

- ``run_fmpy``: a fixed-step Jacobi master over fmpy's FMU2Slave, with the call order of the
  built-in master (crates/maglev-cli/src/master/mod.rs): parameters, setupExperiment, enterInitializationMode,
  stimulus and one exchange in connection order, exitInitializationMode; then per step:
  stimulus, exchange, record, doStep on every FMU; with ``ordering="gauss-seidel"`` the built-in
  master's Gauss-Seidel steps: before the doStep of every FMU after the first (in the order of
  ``fmus``) the connections into it are exchanged again, so that it steps with the outputs of
  the FMUs before it at t + h.
- ``run_libcosim``: the same system in libcosim (libcosimpy): local slaves, connections,
  initial values, an override manipulator for the stimulus (set before each step), a
  last-value observer read after each step. libcosim's fixed-step algorithm is Jacobi too
  and iterates the connections in initialization mode.

A system is given as: ``fmus`` {instance: path}, ``params`` {instance: {variable: value}},
``connections`` [("a.out", "b.in")], ``stimulus(t) -> {"instance.variable": value}`` and
``record`` ["instance.variable"]. Both return an array with a first column ``time``.
"""

from __future__ import annotations

import csv
import math

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave

G = 9.81


def read_csv(path):
    """A CSV the built-in master wrote: (column names, array of rows)."""
    with open(path, newline="") as f:
        r = csv.reader(f)
        names = next(r)
        return names, np.array([[float(x) for x in row] for row in r])


def columns_differing(names, rows, ref, rel=1e-12):
    """Columns (after time) where ``rows`` and ``ref`` differ by more than ``rel`` times the
    column's magnitude (at least 1): one message each, with the largest difference."""
    bad = []
    for c in range(1, len(names)):
        scale = max(1.0, float(np.max(np.abs(ref[:, c]))))
        d = float(np.max(np.abs(rows[:, c] - ref[:, c])))
        if not d <= rel * scale:
            k = int(np.argmax(np.abs(rows[:, c] - ref[:, c])))
            bad.append(f"{names[c]}: max diff {d:.3e} at t = {rows[k, 0]}")
    return bad


def weight_drop_force(t, t0, m=0.6, height=0.07, dur=0.005):
    """crates/maglev-cli/src/scenarios.rs weight_drop_force: half-sine pulse carrying m sqrt(2 g h), then m g."""
    if t < t0:
        return 0.0
    p = m * math.sqrt(2 * G * height)
    amp = p * math.pi / (2 * dur)
    pulse = amp * math.sin(math.pi * (t - t0) / dur) if t <= t0 + dur else 0.0
    return m * G + pulse


class Slave:
    def __init__(self, name, path):
        self.name = name
        md = fmpy.read_model_description(str(path))
        self.vars = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
        self.fmu = FMU2Slave(
            guid=md.guid, unzipDirectory=fmpy.extract(str(path)), modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name
        )
        self.fmu.instantiate()

    def set(self, var, x):
        if var not in self.vars:
            raise KeyError(f"{self.name} has no variable {var!r}")
        vr, ty = self.vars[var]
        if ty == "Real":
            self.fmu.setReal([vr], [float(x)])
        elif ty in ("Integer", "Enumeration"):
            self.fmu.setInteger([vr], [int(round(x))])
        else:
            self.fmu.setBoolean([vr], [bool(x)])

    def get(self, var):
        vr, ty = self.vars[var]
        if ty == "Real":
            return self.fmu.getReal([vr])[0]
        if ty in ("Integer", "Enumeration"):
            return float(self.fmu.getInteger([vr])[0])
        return float(self.fmu.getBoolean([vr])[0])


def _split(dotted):
    s, v = dotted.split(".", 1)
    return s, v


def run_fmpy(fmus, params, connections, t_end, h, stimulus, record, ordering="jacobi"):
    if ordering not in ("jacobi", "gauss-seidel"):
        raise ValueError(f"ordering {ordering!r}: expected 'jacobi' or 'gauss-seidel'")
    slaves = {name: Slave(name, path) for name, path in fmus.items()}
    order = list(fmus)
    try:
        for name, ps in params.items():
            for k, v in ps.items():
                slaves[name].set(k, v)
        conns = [(slaves[_split(a)[0]], _split(a)[1], slaves[_split(b)[0]], _split(b)[1]) for a, b in connections]
        rec = [(slaves[_split(r)[0]], _split(r)[1]) for r in record]

        def apply(t):
            for k, v in stimulus(t).items():
                s, var = _split(k)
                slaves[s].set(var, v)

        def exchange():
            for a, av, b, bv in conns:
                b.set(bv, a.get(av))

        for n in order:
            slaves[n].fmu.setupExperiment(startTime=0.0, stopTime=t_end)
        for n in order:
            slaves[n].fmu.enterInitializationMode()
        apply(0.0)
        exchange()
        for n in order:
            slaves[n].fmu.exitInitializationMode()
        steps = round(t_end / h)
        rows = np.empty((steps + 1, len(rec) + 1))
        for k in range(steps + 1):
            t = k * h
            if k > 0:
                apply(t)
                exchange()
            rows[k, 0] = t
            for j, (s, var) in enumerate(rec, start=1):
                rows[k, j] = s.get(var)
            if k < steps:
                for i, n in enumerate(order):
                    if ordering == "gauss-seidel" and i > 0:
                        for a, av, b, bv in conns:
                            if b is slaves[n]:
                                b.set(bv, a.get(av))
                    slaves[n].fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        for n in order:
            slaves[n].fmu.terminate()
    finally:
        for s in slaves.values():
            try:
                s.fmu.freeInstance()
            except Exception:  # pragma: no cover - cleanup after a failure
                pass
    return rows


def quiet_libcosim():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)


def variable_refs(execution, index):
    return {v.name.decode(): (v.reference, v.type) for v in execution.slave_variables(index)}


def run_libcosim(fmus, params, connections, t_end, h, stimulus, record):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    quiet_libcosim()
    step_ns = int(round(h * 1e9))
    ex = CosimExecution.from_step_size(step_size=step_ns)
    index = {}
    for name, path in fmus.items():
        index[name] = ex.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name=name))
        assert index[name] >= 0, f"libcosim could not load {path}"
    refs = {name: variable_refs(ex, i) for name, i in index.items()}

    def ref(dotted):
        s, v = _split(dotted)
        if v not in refs[s]:
            raise KeyError(f"{s} has no variable {v!r}")
        return index[s], refs[s][v]

    for name, ps in params.items():
        for k, v in ps.items():
            i, (vr, ty) = ref(f"{name}.{k}")
            if ty == CosimVariableType.REAL.value:
                ok = ex.real_initial_value(i, vr, float(v))
            elif ty == CosimVariableType.INTEGER.value:
                ok = ex.integer_initial_value(i, vr, int(round(v)))
            else:
                ok = ex.boolean_initial_value(i, vr, bool(v))
            assert ok, f"libcosim refused the initial value {name}.{k} = {v}"
    for a, b in connections:
        ia, (va, ta) = ref(a)
        ib, (vb, _) = ref(b)
        assert ta == CosimVariableType.REAL.value, f"{a}: only Real connections here"
        # connect_real_variables returns the C status (0 = success), not a bool.
        assert ex.connect_real_variables(ia, va, ib, vb) == 0, f"libcosim refused the connection {a} -> {b}"
    manip = CosimManipulator.create_override()
    assert ex.add_manipulator(manipulator=manip)
    obs = CosimObserver.create_last_value()
    assert ex.add_observer(observer=obs)
    rec = [ref(r) for r in record]

    def apply(t):
        for k, v in stimulus(t).items():
            i, (vr, _) = ref(k)
            manip.slave_real_values(i, [vr], [float(v)])

    steps = round(t_end / h)
    rows = np.empty((steps, len(rec) + 1))
    for k in range(steps):
        apply(k * h)
        assert ex.step(), f"libcosim step {k} failed"
        rows[k, 0] = (k + 1) * h
        for j, (i, (vr, ty)) in enumerate(rec, start=1):
            if ty == CosimVariableType.REAL.value:
                rows[k, j] = obs.last_real_values(i, [vr])[0]
            else:
                rows[k, j] = float(obs.last_integer_values(i, [vr])[0])
    return rows
