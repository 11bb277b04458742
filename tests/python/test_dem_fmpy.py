"""Seed 001 FMUs (DemPlant, DemController) in fmpy.

- ``fmpy validate`` accepts both and their modelDescription.xml is their interface table;
- a co-simulation master over fmpy's FMU2Slave, written from the algorithm that
  crates/maglev-cli/src/master/mod.rs states (and crates/maglev-cli/src/dem_scenarios.rs drives), reproduces the built-in
  master's results for both controllers;
- from this master's own results: with the ideal current loop d1'' = v1 and d2'' = v2
  (eq 24), and under decoupling the undisturbed point moves at most a fifth of what it moves
  under the PID reference.

The algorithm (the built-in one, call for call):

1. instantiate plant, then controller; auto-connect by name (per slave in order, its outputs
   sorted by name, each to the same-named input of the other slave); set the scenario's
   parameters (shared ones on every FMU that has them, then the plant's, the controller's,
   then controller.mode, then the run's extras), fmi2SetupExperiment(0, t_end) and
   fmi2EnterInitializationMode on both;
2. stimulus at t = 0 (controller.d1_ref, d2_ref; plant.N1, N2; controller.N1, N2), exchange
   every connection once (get the output, set the input, in connection order),
   fmi2ExitInitializationMode on both;
3. for k = 0 ... n: t = k h; for k > 0: stimulus at t, exchange; record a row; for k < n:
   fmi2DoStep(t, h) on plant, then controller.

Reading several outputs of one FMU in one fmi2GetReal call, and setting several inputs in one
fmi2SetReal call, gives the same numbers as one call per variable (the outputs are functions of
the state and the inputs set so far; the last exchange sets every input before the row is
read), and keeps this pure-Python loop fast enough.
"""

from __future__ import annotations

import math
import re
import subprocess

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

import test_validate
from conftest import REPO_ROOT
from cosim_helpers import columns_differing, read_csv

DEM_FMUS = ("DemPlant", "DemController")

# ---- the scenarios, as in crates/maglev-cli/src/dem_scenarios.rs (checked by test_scenarios_match_rust) ----

H = 1e-4
GAP0 = 0.005
N_NOMINAL = 36.5
DELTA_N = 20.0
LOAD_TIME = 3.0
SQUARE_START = 2.0
SQUARE_AMPLITUDE = 0.002
SQUARE_PERIOD = 5.0
CONTROLLERS = [("decoupling", 0.0), ("pid", 1.0)]


def load_step_on_b(t):
    n2 = N_NOMINAL + DELTA_N if t >= LOAD_TIME else N_NOMINAL
    return (GAP0, GAP0, N_NOMINAL, n2, N_NOMINAL, n2)


def square_on_a(t):
    if t < SQUARE_START:
        d1 = GAP0
    elif math.fmod(t - SQUARE_START, SQUARE_PERIOD) < SQUARE_PERIOD / 2.0:
        d1 = GAP0 + SQUARE_AMPLITUDE
    else:
        d1 = GAP0 - SQUARE_AMPLITUDE
    return (d1, GAP0, N_NOMINAL, N_NOMINAL, N_NOMINAL, N_NOMINAL)


SCENARIOS = {
    "dem-load": {"t_end": 6.0, "t_disturbance": LOAD_TIME, "disturbed": 1, "shared": [], "plant": [("d1_0", 0.005), ("d2_0", 0.005)], "controller": [], "stimulus": load_step_on_b},
    "dem-gap": {"t_end": 11.5, "t_disturbance": SQUARE_START, "disturbed": 0, "shared": [], "plant": [("d1_0", 0.005), ("d2_0", 0.005)], "controller": [], "stimulus": square_on_a},
}

# Stimulus targets, in the order dem_scenarios::apply sets them.
STIMULUS_TARGETS = [("controller", "d1_ref"), ("controller", "d2_ref"), ("plant", "N1"), ("plant", "N2"), ("controller", "N1"), ("controller", "N2")]

RECORD = [
    "controller.d1_ref", "controller.d2_ref", "plant.d1", "plant.d2", "plant.d1_dot", "plant.d2_dot",
    "plant.d1_ddot", "plant.d2_ddot", "plant.delta1", "plant.delta2", "plant.i1", "plant.i2",
    "plant.F1", "plant.F2", "plant.N1", "plant.N2", "controller.u1", "controller.u2",
    "controller.i1_cmd", "controller.i2_cmd", "controller.v1", "controller.v2",
    "plant.contact1", "plant.contact2",
]

EXPECTED_CONNECTIONS = [
    ("plant.d1", "controller.d1"), ("plant.d1_dot", "controller.d1_dot"), ("plant.d2", "controller.d2"),
    ("plant.d2_dot", "controller.d2_dot"), ("plant.i1", "controller.i1"), ("plant.i2", "controller.i2"),
    ("controller.i1_cmd", "plant.i1_cmd"), ("controller.i2_cmd", "plant.i2_cmd"),
    ("controller.u1", "plant.u1"), ("controller.u2", "plant.u2"),
]

# Python-master runs: the load scenario up to 4 s (1 s after the load step: both peaks and
# most of the PID's recovery) and the gap scenario up to 3 s (the first set-point step and the
# coupling peak it causes on B); the full runs would add ~25 s of pure-Python stepping for no
# new code path. The built-in master's rows up to there are compared.
HORIZON = {"dem-load": 4.0, "dem-gap": 3.0}


def rust_round(x):
    return int(math.copysign(math.floor(abs(x) + 0.5), x))


class Slave:
    def __init__(self, name, path, unzipdir):
        self.name = name
        self.md = fmpy.read_model_description(str(path))
        fmpy.extract(str(path), unzipdir=str(unzipdir))
        self.vars = {}
        for v in self.md.modelVariables:
            kind = "Integer" if v.type == "Enumeration" else v.type
            role = v.causality if v.causality in ("input", "output") else "other"
            self.vars[v.name] = (v.valueReference, kind, role)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzipdir), modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)

    def set(self, name, x):
        vr, kind, _ = self.vars[name]
        if kind == "Real":
            self.fmu.setReal([vr], [float(x)])
        elif kind == "Integer":
            self.fmu.setInteger([vr], [rust_round(x)])
        else:
            self.fmu.setBoolean([vr], [x != 0.0])


def auto_connect(slaves):
    conns = []
    for i, s in enumerate(slaves):
        for name in sorted((n for n, v in s.vars.items() if v[2] == "output"), key=lambda n: n.encode()):
            vr, kind, _ = s.vars[name]
            for j, t in enumerate(slaves):
                w = t.vars.get(name)
                if i != j and w is not None and w[2] == "input" and w[1] == kind:
                    conns.append((i, vr, j, w[0], kind, f"{s.name}.{name}", f"{t.name}.{name}"))
    return conns


def run_master(scenario, mode, plant_fmu, ctrl_fmu, workdir, t_end, extra=(), stimulus=None):
    """The built-in master's algorithm over FMU2Slave. Returns (names, rows)."""
    sc = SCENARIOS[scenario]
    stim = stimulus or sc["stimulus"]
    slaves = [Slave("plant", plant_fmu, workdir / "plant"), Slave("controller", ctrl_fmu, workdir / "controller")]
    by_name = {s.name: s for s in slaves}
    for s in slaves:
        s.fmu.instantiate(loggingOn=False)
    try:
        conns = auto_connect(slaves)
        assert all(c[4] == "Real" for c in conns)
        for k, v in sc["shared"]:
            for s in slaves:
                if k in s.vars:
                    s.set(k, v)
        for k, v in sc["plant"]:
            slaves[0].set(k, v)
        for k, v in sc["controller"]:
            slaves[1].set(k, v)
        slaves[1].set("mode", mode)
        for dotted, v in extra:
            sname, vname = dotted.split(".", 1)
            by_name[sname].set(vname, v)
        for s in slaves:
            s.fmu.setupExperiment(startTime=0.0, stopTime=t_end)
        for s in slaves:
            s.fmu.enterInitializationMode()

        # Batched calls: per connection group (plant -> controller, controller -> plant).
        groups = []
        for c in conns:
            if groups and groups[-1][0] == c[0] and groups[-1][1] == c[2]:
                groups[-1][2].append(c[1])
                groups[-1][3].append(c[3])
            else:
                groups.append((c[0], c[2], [c[1]], [c[3]]))
        stim_sets = {}
        for sname, vname in STIMULUS_TARGETS:
            stim_sets.setdefault(sname, []).append(by_name[sname].vars[vname][0])
        stim_order = {"plant": [2, 3], "controller": [0, 1, 4, 5]}

        def stimulus_at(t):
            x = stim(t)
            for sname in ("controller", "plant"):
                by_name[sname].fmu.setReal(stim_sets[sname], [x[i] for i in stim_order[sname]])

        def exchange():
            for i, j, vr_from, vr_to in groups:
                slaves[j].fmu.setReal(vr_to, slaves[i].fmu.getReal(vr_from))

        rec_real = {"plant": [], "controller": []}
        rec_int = {"plant": [], "controller": []}
        cols = []
        for r in RECORD:
            sname, vname = r.split(".", 1)
            vr, kind, _ = by_name[sname].vars[vname]
            (rec_real if kind == "Real" else rec_int)[sname].append(vr)
            cols.append((sname, kind, len((rec_real if kind == "Real" else rec_int)[sname]) - 1))

        stimulus_at(0.0)
        exchange()
        for s in slaves:
            s.fmu.exitInitializationMode()
        n = round(t_end / H)
        rows = np.empty((n + 1, len(RECORD) + 1))
        for k in range(n + 1):
            t = 0.0 + k * H
            if k > 0:
                stimulus_at(t)
                exchange()
            vals = {}
            for sname in ("plant", "controller"):
                s = by_name[sname]
                vals[(sname, "Real")] = s.fmu.getReal(rec_real[sname]) if rec_real[sname] else []
                vals[(sname, "Integer")] = s.fmu.getInteger(rec_int[sname]) if rec_int[sname] else []
            rows[k, 0] = t
            for c, (sname, kind, idx) in enumerate(cols, start=1):
                rows[k, c] = vals[(sname, kind)][idx]
            if k < n:
                for s in slaves:
                    s.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
        for s in slaves:
            s.fmu.terminate()
    finally:
        for s in slaves:
            try:
                s.fmu.freeInstance()
            except Exception:  # pragma: no cover
                pass
    return ["time"] + RECORD, rows



def peaks(names, rows, t_from):
    t = rows[:, 0]
    sel = t >= t_from
    return [float(np.max(np.abs(rows[sel, names.index(c)] - GAP0))) for c in ("plant.d1", "plant.d2")]


@pytest.fixture(scope="module")
def dem_fmus(fmu_dir):
    paths = {n: fmu_dir / f"{n}.fmu" for n in DEM_FMUS}
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing:
        pytest.fail(f"missing {missing}: run `cargo run --release --bin maglev -- fmu`", pytrace=False)
    return paths


@pytest.fixture(scope="module")
def builtin_runs(maglev_bin, dem_fmus, tmp_path_factory):
    """`maglev simulate dem-load|dem-gap` (built-in master): {(scenario, label): csv path}."""
    out = tmp_path_factory.mktemp("dem-builtin")
    paths = {}
    for scenario in SCENARIOS:
        r = subprocess.run([str(maglev_bin), "simulate", scenario, "--out", str(out), "--no-build"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, f"maglev simulate {scenario}: {r.stdout}\n{r.stderr}"
        for label, _ in CONTROLLERS:
            paths[(scenario, label)] = out / f"{scenario}-{label}.csv"
            assert paths[(scenario, label)].is_file(), r.stdout
    return paths


_runs = {}


@pytest.fixture(scope="module")
def fmpy_runs(dem_fmus, tmp_path_factory):
    def run(scenario, label):
        key = (scenario, label)
        if key not in _runs:
            mode = dict(CONTROLLERS)[label]
            wd = tmp_path_factory.mktemp(f"fmpy-{scenario}-{label}")
            _runs[key] = run_master(scenario, mode, dem_fmus["DemPlant"], dem_fmus["DemController"], wd, HORIZON[scenario])
        return _runs[key]

    return run


# ---- tests ----


@pytest.mark.parametrize("model", DEM_FMUS)
def test_fmpy_validate_accepts(model, dem_fmus):
    problems = validate_fmu(str(dem_fmus[model]))
    assert problems == [], f"{model}: " + "\n".join(problems)


@pytest.mark.parametrize("model", DEM_FMUS)
def test_model_description_is_the_interface_table(model, dem_fmus):
    test_validate.test_model_description_matches_interface_table(model, dem_fmus)
    test_validate.test_model_structure_lists_every_output(model, dem_fmus)
    md = fmpy.read_model_description(str(dem_fmus[model]))
    assert md.coSimulation.modelIdentifier == model and md.modelExchange is None


def test_scenarios_match_rust_source():
    src = (REPO_ROOT / "crates" / "maglev-cli" / "src" / "dem_scenarios.rs").read_text()

    def const(name):
        return float(re.search(r"pub const " + name + r": f64 = ([-0-9.eE+]+);", src).group(1))

    for name, value in [("H", H), ("GAP0", GAP0), ("N_NOMINAL", N_NOMINAL), ("DELTA_N", DELTA_N), ("LOAD_TIME", LOAD_TIME), ("SQUARE_START", SQUARE_START), ("SQUARE_AMPLITUDE", SQUARE_AMPLITUDE), ("SQUARE_PERIOD", SQUARE_PERIOD)]:
        assert const(name) == value, name

    def pairs(text):
        return [(k, float(v)) for k, v in re.findall(r'\(\s*"(\w+)"\s*,\s*([-0-9.eE+]+)\s*\)', text)]

    for name, sc in SCENARIOS.items():
        body = re.search(r'DemScenario\s*\{\s*name:\s*"' + re.escape(name) + r'"(.*?)\n\s*\},', src, re.S).group(1)
        assert float(re.search(r"t_end:\s*([0-9.eE+-]+)", body).group(1)) == sc["t_end"]
        assert int(re.search(r"disturbed:\s*(\d)", body).group(1)) == sc["disturbed"]
        for field in ("shared", "plant", "controller"):
            assert pairs(re.search(field + r":\s*&\[(.*?)\],", body, re.S).group(1)) == sc[field], f"{name}.{field}"
        assert re.search(r"stimulus:\s*(\w+)", body).group(1) == sc["stimulus"].__name__
    assert re.findall(r'\("(\w+)", ([0-9.]+)\)', re.search(r"pub const CONTROLLERS.*?= \[(.*?)\];", src, re.S).group(1)) == [(l, str(m)) for l, m in CONTROLLERS]
    rec = re.search(r"pub const RECORD: &\[&str\] = &\[(.*?)\];", src, re.S).group(1)
    assert re.findall(r'"([\w.]+)"', rec) == RECORD
    apply_body = re.search(r"pub fn apply\(.*?\n\}", src, re.S).group(0)
    assert re.findall(r'\("(\w+)", "(\w+)", st\.\w+\)', apply_body) == STIMULUS_TARGETS
    # The stimuli's logic (the bodies Python mirrors).
    assert "if t >= LOAD_TIME { N_NOMINAL + DELTA_N } else { N_NOMINAL }" in src
    assert "(t - SQUARE_START) % SQUARE_PERIOD < SQUARE_PERIOD / 2.0" in src


def test_auto_connect_order(dem_fmus, tmp_path):
    slaves = [Slave("plant", dem_fmus["DemPlant"], tmp_path / "p"), Slave("controller", dem_fmus["DemController"], tmp_path / "c")]
    assert [(c[5], c[6]) for c in auto_connect(slaves)] == EXPECTED_CONNECTIONS


@pytest.mark.parametrize("scenario,label", [(s, l) for s in SCENARIOS for l, _ in CONTROLLERS])
def test_fmpy_master_reproduces_builtin_master(scenario, label, fmpy_runs, builtin_runs):
    names, rows = fmpy_runs(scenario, label)
    rnames, ref = read_csv(builtin_runs[(scenario, label)])
    assert rnames == names
    ref = ref[: rows.shape[0]]
    assert np.array_equal(ref[:, 0], rows[:, 0]), "communication points differ"
    bad = columns_differing(names, rows, ref)
    assert not bad, f"{scenario}/{label}: " + "; ".join(bad)
    for c in ("plant.d1", "plant.d2"):
        j = names.index(c)
        assert np.max(np.abs(rows[:, j] - ref[:, j])) <= 1e-9


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_undisturbed_point_moves_at_most_a_fifth_under_decoupling(scenario, fmpy_runs):
    sc = SCENARIOS[scenario]
    u = 1 - sc["disturbed"]
    dec = peaks(*fmpy_runs(scenario, "decoupling"), sc["t_disturbance"])
    pid = peaks(*fmpy_runs(scenario, "pid"), sc["t_disturbance"])
    assert 5.0 * dec[u] <= pid[u], f"{scenario}: undisturbed point moves {dec[u] * 1e6:.2f} um (decoupling), {pid[u] * 1e6:.2f} um (PID)"


def test_ideal_current_loop_gives_d_ddot_equal_v(dem_fmus, tmp_path):
    """Eq (24) through this master: plant ideal_current, controller mode 2, set-points and
    measured loads changing every 20 ms (pseudo-random, fixed seed)."""
    rng = np.random.default_rng(1)
    seg = [(rng.uniform(0.0035, 0.0065), rng.uniform(0.0035, 0.0065), *(2 * [0.0])) for _ in range(30)]
    loads = rng.uniform(0.0, 80.0, size=(30, 2))

    def stim(t):
        k = min(int(t / 0.02), 29)
        n1, n2 = loads[k]
        return (seg[k][0], seg[k][1], n1, n2, n1, n2)

    names, rows = run_master("dem-load", 2.0, dem_fmus["DemPlant"], dem_fmus["DemController"], tmp_path, 0.6, extra=[("plant.ideal_current", 1.0)], stimulus=stim)
    col = {n: rows[:, i] for i, n in enumerate(names)}
    for a, v in (("plant.d1_ddot", "controller.v1"), ("plant.d2_ddot", "controller.v2")):
        rel = np.abs(col[a] - col[v]) / np.maximum(np.abs(col[v]), 9.81)
        assert rel.max() <= 1e-9, f"{a} vs {v}: {rel.max():.3e}"
    assert np.max(np.abs(col["controller.v1"])) > 3.0
