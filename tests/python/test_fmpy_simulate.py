"""Each FMU on its own through fmpy.simulate_fmu (fmpy's own co-simulation loop).

- the plant with its default experiment and with output_interval = 0.1/3 (communication
  points like 0.03333333333333333, 0.06666666666666667, step sizes that are not the same
  binary number, a last point that has to land on stopTime): finite outputs;
- the plant fed u = R i_eq (i_eq computed here from eq (5) and (21), not read from the FMU)
  stays at the 5 mm equilibrium for 0.2 s, open loop;
- the controller fed constant equilibrium measurements commands u = R i_eq.
"""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave

# physics constants of src/physics/mod.rs and the default parameters of the interface tables
G = 9.81
MU0 = 4.0e-7 * math.pi
M1 = 7.4
N_TURNS = 830.0
R_COIL = 3.3
K1 = 19.955073
K2 = 0.00135773
K_T = 20000.0
U_MAX = 100.0
GAP_LAND = 0.008
GAP_EQ = 0.005

# Equilibrium at 5 mm with the fitted force law eq (21): F = k1 B^2 / (gap + k2) = m1 g,
# and eq (5): B = mu0 N i / (2 gap).
B_EQ = math.sqrt(M1 * G * (GAP_EQ + K2) / K1)
I_EQ = 2.0 * GAP_EQ * B_EQ / (MU0 * N_TURNS)
U_EQ = R_COIL * I_EQ

PLANT_INPUTS = ["u", "F_track", "F_magnet", "z_track_in", "v_track_in"]
CONTROLLER_INPUTS = ["gap", "B", "a_magnet", "gap_ref", "z_track", "v_track"]


def constant_input(t_end: float, **values) -> np.ndarray:
    """A structured array for simulate_fmu(input=...): the values held from 0 to t_end."""
    names = list(values)
    dtype = [("time", np.float64)] + [(n, np.float64) for n in names]
    return np.array([(0.0, *values.values()), (t_end, *values.values())], dtype=dtype)


def assert_finite(result):
    bad = [n for n in result.dtype.names if not np.all(np.isfinite(result[n]))]
    assert not bad, f"non-finite values in {bad}"


def test_equilibrium_numbers():
    # model-notes: 0.1521 T and 1.458 A at 5 mm (also checked in src/physics)
    assert abs(B_EQ - 0.1521) < 5e-5
    assert abs(I_EQ - 1.458) < 1e-3
    assert 4.8 < U_EQ < 4.82


# ---- the plant alone ----


def test_plant_default_experiment(plant_fmu):
    """Default experiment (0..2 s), u = 0: the flux decays and the magnet drops onto its skids."""
    md = fmpy.read_model_description(str(plant_fmu))
    r = fmpy.simulate_fmu(str(plant_fmu))
    assert_finite(r)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    # fmpy records every output (Reals first, then Integers), after the time column.
    assert r.dtype.names[0] == "time" and sorted(r.dtype.names[1:]) == sorted(outputs)
    assert r["time"][0] == 0.0
    assert r["time"][-1] == float(md.defaultExperiment.stopTime)
    # starts levitating in equilibrium at gap0 = 5 mm (the default start values)
    assert r["gap"][0] == pytest.approx(GAP_EQ, abs=1e-15)  # gap = z_magnet - z_track: rounding
    assert math.isclose(r["i"][0], I_EQ, rel_tol=1e-12)
    assert math.isclose(r["F_em"][0], M1 * G, rel_tol=1e-12)
    # no voltage: ends resting on the landing skids at gap_land (contact = 2), never beyond
    assert r["gap"][-1] == pytest.approx(GAP_LAND, abs=1e-12)
    assert r["contact"][-1] == 2
    assert np.all(r["gap"] <= GAP_LAND + 1e-12)
    assert np.all(r["gap"] >= GAP_EQ - 1e-12)
    assert abs(r["i"][-1]) < 1e-3 * I_EQ


def test_plant_output_interval_one_thirtieth(plant_fmu):
    """output_interval = 0.1/3: 60 steps whose sizes differ in the last bits; the last one
    lands on stopTime = 2."""
    h = 0.1 / 3
    r = fmpy.simulate_fmu(str(plant_fmu), output_interval=h)
    assert_finite(r)
    t = r["time"]
    assert len(t) == 61
    assert np.array_equal(t, np.arange(61) * h)  # fmpy's grid: start + k * interval
    assert len(set(np.diff(t).tolist())) > 1, "expected step sizes that differ in the last bits"
    assert t[-1] == 2.0
    assert r["gap"][0] == pytest.approx(GAP_EQ, abs=1e-15)  # gap = z_magnet - z_track: rounding
    assert r["gap"][-1] == pytest.approx(GAP_LAND, abs=1e-12)
    assert r["contact"][-1] == 2
    # the same physics as with small steps (the FMU substeps internally with h_max = 1e-4;
    # the landing on the skids is resolved to a substep, so the two grids see it up to
    # 1e-4 s apart: 2e-6 of the current)
    fine = fmpy.simulate_fmu(str(plant_fmu), stop_time=0.2, output_interval=1e-3, output=["gap", "i"])
    for k in (3, 6):  # t = 0.1, 0.2 are on both grids
        j = int(np.argmin(np.abs(fine["time"] - t[k])))
        assert abs(fine["time"][j] - t[k]) < 1e-12
        assert r["gap"][k] == pytest.approx(fine["gap"][j], abs=1e-9)
        assert r["i"][k] == pytest.approx(fine["i"][j], rel=5e-6, abs=1e-9)


@pytest.mark.parametrize("track_model", [0, 1], ids=["rigid", "elastic"])
@pytest.mark.parametrize("output_interval", [1e-4, 0.1 / 3], ids=["h=1e-4", "h=0.1/3"])
def test_plant_holds_equilibrium_with_u_eq(plant_fmu, track_model, output_interval):
    """u = R i_eq (constant input, open loop): stays at 5 mm for 0.2 s."""
    t_end = 0.2
    inp = constant_input(t_end, u=U_EQ, F_track=0.0, F_magnet=0.0, z_track_in=0.0, v_track_in=0.0)
    r = fmpy.simulate_fmu(
        str(plant_fmu),
        stop_time=t_end,
        output_interval=output_interval,
        input=inp,
        start_values={"track_model": track_model},
        output=["gap", "i", "B", "F_em", "z_track", "v_track", "a_magnet", "contact"],
    )
    assert_finite(r)
    assert r["time"][-1] == pytest.approx(t_end, abs=1e-12)
    assert math.isclose(r["i"][0], I_EQ, rel_tol=1e-12), f"i(0) = {r['i'][0]}, i_eq = {I_EQ}"
    assert math.isclose(r["B"][0], B_EQ, rel_tol=1e-12)
    dev = np.max(np.abs(r["gap"] - GAP_EQ))
    assert dev < 1e-7, f"gap left 5 mm by {dev * 1e6:.4f} um within {t_end} s"
    assert np.max(np.abs(r["i"] - I_EQ)) < 1e-6 * I_EQ
    assert np.max(np.abs(r["a_magnet"])) < 1e-6
    assert np.all(r["contact"] == 0)
    z_static = 0.0 if track_model == 0 else M1 * G / K_T  # the track carries the magnet's weight
    assert np.max(np.abs(r["z_track"] - z_static)) < 1e-9
    assert np.max(np.abs(r["v_track"])) < 1e-9


def test_plant_steps_past_accumulated_time(plant_fmu, tmp_path):
    """A master that accumulates t += 0.1 ends at 0.30000000000000004 with stopTime = 0.3:
    the FMU accepts this last step (its time is the master's t + h)."""
    md = fmpy.read_model_description(str(plant_fmu))
    fmpy.extract(str(plant_fmu), unzipdir=str(tmp_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(tmp_path), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0, stopTime=0.3)
        fmu.enterInitializationMode()
        fmu.setReal([vr["u"]], [U_EQ])
        fmu.exitInitializationMode()
        t, h = 0.0, 0.1
        for _ in range(3):
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            t += h
        assert t == 0.30000000000000004
        gap, i = fmu.getReal([vr["gap"], vr["i"]])
        assert abs(gap - GAP_EQ) < 1e-7
        assert math.isclose(i, I_EQ, rel_tol=1e-6)
        fmu.terminate()
    finally:
        fmu.freeInstance()


# ---- the controller alone ----


def test_controller_default_experiment(controller_fmu):
    md = fmpy.read_model_description(str(controller_fmu))
    r = fmpy.simulate_fmu(str(controller_fmu))
    assert_finite(r)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    # fmpy records every output (Reals first, then Integers), after the time column.
    assert r.dtype.names[0] == "time" and sorted(r.dtype.names[1:]) == sorted(outputs)
    assert r["time"][-1] == float(md.defaultExperiment.stopTime)
    assert np.all(np.abs(r["u"]) <= U_MAX)


@pytest.mark.parametrize("track_model", [0, 1], ids=["rigid", "elastic"])
@pytest.mark.parametrize("output_interval", [1e-4, 0.1 / 3], ids=["h=1e-4", "h=0.1/3"])
def test_controller_constant_equilibrium_inputs(controller_fmu, track_model, output_interval):
    """Measurements of the plant at rest in equilibrium: the controller asks for F = m1 g,
    B_des = B_eq and u = R i_eq, and its track estimates stay at the static deflection."""
    t_end = 0.2
    inp = constant_input(t_end, gap=GAP_EQ, B=B_EQ, a_magnet=0.0, gap_ref=GAP_EQ, z_track=0.0, v_track=0.0)
    r = fmpy.simulate_fmu(
        str(controller_fmu),
        stop_time=t_end,
        output_interval=output_interval,
        input=inp,
        start_values={"track_model": track_model},
    )
    assert_finite(r)
    assert r["time"][-1] == pytest.approx(t_end, abs=1e-12)
    assert np.max(np.abs(r["u"] - U_EQ)) < 1e-6 * U_EQ, f"u in [{r['u'].min()}, {r['u'].max()}], R i_eq = {U_EQ}"
    assert np.max(np.abs(r["B_des"] - B_EQ)) < 1e-9
    assert np.max(np.abs(r["F_des"] - M1 * G)) < 1e-6
    z_static = 0.0 if track_model == 0 else M1 * G / K_T
    assert np.max(np.abs(r["z_track_est"] - z_static)) < 1e-9
    assert np.max(np.abs(r["v_track_est"])) < 1e-9
    assert np.max(np.abs(r["gap_rate_est"])) < 1e-9
