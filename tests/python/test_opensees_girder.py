"""A bridge from a real finite-element program: an OpenSees girder exported with pythonfmu.

tests/python/opensees_girder/opensees_girder.py builds the girder in OpenSees (openseespy):
elasticBeamColumn elements, Rayleigh damping, a Newmark transient stepped once per
fmi2DoStep, the load shared between the nodes of the element it stands on. It is coupled in
place of the track to the Rust plant and controller exactly as GuidewayBeam.fmu is
(docs/coupling.md), with fmpy as the master in the issue's Gauss-Seidel order controller,
plant, girder (h = 1e-4 s); the controller has its defaults, told the span's first mode at
midspan (track_model = 1, m2 = rhoA L, phi1 = 1, k_t = m2 omega1^2).

Checked against independent expectations:
- OpenSees' natural frequencies: eq (10) for one span; for two equal spans continuous over
  the middle support the first mode is the single span's (antisymmetric, the support a
  node) and the second has lambda L = 3.9266 (beam tables: tan(lambda L) = tanh(lambda L));
- (a) one span, magnet at midspan, against GuidewayBeam (10 modes) on the same girder: the
  static deflection is F L^3/(48 EI); a set-point step gives the same gap within 0.5 um
  (0.1 % of the 444 um peak); a dropped weight within 2 % of the peak deviation, the
  difference coming from when each applies the weight (GuidewayBeam holds F_ext over a step,
  Newmark applies the step-end load, a lag of h/2: the difference halves with h, tested);
- (b) two 2 m spans continuous over the middle support, which GuidewayBeam cannot represent:
  the static deflection under the magnet at the middle of span 1 is 23 F L^3/(1536 EI)
  (0.72 of the simply supported span's), and the magnet crosses both spans at 20 m/s from a
  rigid approach onto a rigid far side, levitating throughout;
- one girder per process: a second instance takes OpenSees' model over and the first one's
  step fails.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from conftest import REPO_ROOT
from cosim_helpers import Slave, run_fmpy, weight_drop_force

sys.path.insert(0, str(REPO_ROOT / "tests" / "python" / "opensees_girder"))
import opensees_girder  # noqa: E402  (the model's own build function, for the eigenvalue check)

ops = pytest.importorskip("openseespy.opensees", reason="openseespy is not installed (tests/python/requirements.txt)")

G = 9.81
M1 = 7.4
# The girder: the rig as a 1 m girder (13.8 Hz).
EI_RIG, RHO_A_RIG, SPAN_RIG = 205.31964509368674, 2.66, 1.0
# The crossing's 2 m spans (crates/maglev-cli/src/crossing.rs): 19.6 kg, first mode 13.8 Hz.
OMEGA1 = math.sqrt(20000.0 / 2.66)
SPAN2, RHO_A2 = 2.0, 9.8
EI2 = OMEGA1**2 * RHO_A2 * (SPAN2 / math.pi) ** 4

CONNECTIONS = [
    ("plant.F_load", "beam.F"),
    ("beam.z_load", "plant.z_track_in"),
    ("beam.v_load", "plant.v_track_in"),
    ("beam.a_load", "plant.a_track_in"),
    ("plant.B", "controller.B"),
    ("plant.a_magnet", "controller.a_magnet"),
    ("plant.gap", "controller.gap"),
    ("plant.v_track", "controller.v_track"),
    ("plant.z_track", "controller.z_track"),
    ("controller.u", "plant.u"),
]
RECORD = ["plant.gap", "beam.z_load", "plant.contact", "beam.x_load"]


def told_first_mode(rho_a, span, ei):
    m2 = rho_a * span
    omega1 = (math.pi / span) ** 2 * math.sqrt(ei / rho_a)
    return {"track_model": 1, "m2": m2, "phi1": 1.0, "k_t": m2 * omega1**2}


def run(fmus, beam, beam_params, controller, t_end, stimulus, h=1e-4):
    """controller, plant, girder in fmpy, Gauss-Seidel in that order."""
    return run_fmpy(
        {"controller": fmus["LevitationController"], "plant": fmus["MaglevPlant"], "beam": beam},
        {"controller": controller, "plant": {"track_model": 2}, "beam": beam_params},
        CONNECTIONS,
        t_end,
        h,
        stimulus,
        RECORD,
        ordering="gauss-seidel",
    )


def test_opensees_frequencies_are_beam_theory():
    w = opensees_girder.build_girder(ops, EI_RIG, RHO_A_RIG, SPAN_RIG, 1, 20, 3)
    for i in (1, 2, 3):
        exact = (i * math.pi / SPAN_RIG) ** 2 * math.sqrt(EI_RIG / RHO_A_RIG)
        assert w[i - 1] / exact - 1 == pytest.approx(0.0, abs=1e-3), f"mode {i}: {w[i - 1]} vs eq (10) {exact}"
    w2 = opensees_girder.build_girder(ops, EI2, RHO_A2, SPAN2, 2, 20, 2)
    root = math.sqrt(EI2 / RHO_A2)
    assert w2[0] / ((math.pi / SPAN2) ** 2 * root) - 1 == pytest.approx(0.0, abs=1e-3)
    assert w2[1] / ((3.9266 / SPAN2) ** 2 * root) - 1 == pytest.approx(0.0, abs=1e-3)
    ops.wipe()


def step_stimulus(t):
    return {"controller.gap_ref": 0.0055 if 0.02 <= t < 0.15 else 0.005, "beam.F_ext": 0.0}


def drop_stimulus(t):
    return {"controller.gap_ref": 0.005, "beam.F_ext": weight_drop_force(t, 0.05, 0.2, 0.02)}


def test_one_span_matches_guideway_beam(fmu_paths, opensees_girder_fmu):
    """(a): the issue's girder, magnet at midspan; GuidewayBeam with 10 modes and F_hold = 2
    (the load interpolated over a step, as Newmark takes it)."""
    ctrl = told_first_mode(RHO_A_RIG, SPAN_RIG, EI_RIG)
    gb = {"x0": 0.5, "n_modes": 10, "F_hold": 2}
    osg = {"x0": 0.5}
    out = {}
    for name, stim, t_end in (("step", step_stimulus, 0.3), ("drop", drop_stimulus, 0.4)):
        a = run(fmu_paths, opensees_girder_fmu, osg, ctrl, t_end, stim)
        b = run(fmu_paths, fmu_paths["GuidewayBeam"], gb, ctrl, t_end, stim)
        assert np.all(a[:, 3] == 0) and np.all(b[:, 3] == 0), f"{name}: the magnet touched a stop"
        peak = np.max(np.abs(b[:, 1] - 0.005))
        diff = np.max(np.abs(a[:, 1] - b[:, 1]))
        out[name] = (diff, peak)
        print(f"{name}: OpenSees vs GuidewayBeam gap differ by {diff * 1e6:.3f} um of a {peak * 1e6:.1f} um peak deviation")
        # Same static deflection under the magnet's weight: F L^3 / (48 EI).
        exact = M1 * G * SPAN_RIG**3 / (48 * EI_RIG)
        assert a[0, 2] == pytest.approx(exact, rel=2e-4) and b[0, 2] == pytest.approx(exact, rel=5e-4)
    assert out["step"][0] < 0.5e-6 and out["step"][0] < 1e-3 * out["step"][1]
    assert out["drop"][0] < 0.02 * out["drop"][1]
    # The drop's difference is the h/2 lag of F_ext in Newmark's step-end load: first order in h.
    a = run(fmu_paths, opensees_girder_fmu, osg, dict(ctrl, Ts=1e-4), 0.2, drop_stimulus, h=5e-5)
    b = run(fmu_paths, fmu_paths["GuidewayBeam"], gb, dict(ctrl, Ts=1e-4), 0.2, drop_stimulus, h=5e-5)
    half = np.max(np.abs(a[:, 1] - b[:, 1]))
    print(f"drop with h = 5e-5 s: {half * 1e6:.3f} um")
    assert 0.4 < half / out["drop"][0] < 0.65


def test_two_continuous_spans_static_deflection(fmu_paths, opensees_girder_fmu):
    """(b), statically: the magnet's weight at the middle of span 1 of two continuous spans."""
    params = {"EI": EI2, "rhoA": RHO_A2, "L": SPAN2, "n_spans": 2, "x0": 0.5 * SPAN2}
    rows = run(fmu_paths, opensees_girder_fmu, params, told_first_mode(RHO_A2, SPAN2, EI2), 0.05, lambda t: {"controller.gap_ref": 0.005})
    f = M1 * G
    continuous = 23 * f * SPAN2**3 / (1536 * EI2)
    assert rows[0, 2] == pytest.approx(continuous, rel=1e-3), f"{rows[0, 2]} vs 23 F L^3/(1536 EI) = {continuous}"
    assert rows[0, 2] < 0.75 * f * SPAN2**3 / (48 * EI2)
    assert np.all(rows[:, 3] == 0)


def test_magnet_crosses_two_continuous_spans_levitating(fmu_paths, opensees_girder_fmu):
    """(b): from the rigid approach over two continuous 2 m spans onto the rigid far side at
    20 m/s, the load moving from element to element; levitating throughout."""
    v, x0 = 20.0, -1.0
    t_end = (2 * SPAN2 - x0 + 1.0) / v
    params = {"EI": EI2, "rhoA": RHO_A2, "L": SPAN2, "n_spans": 2, "x0": x0, "V": v}
    rows = run(fmu_paths, opensees_girder_fmu, params, told_first_mode(RHO_A2, SPAN2, EI2), t_end, lambda t: {"controller.gap_ref": 0.005})
    x, gap, z = rows[:, 4], rows[:, 1], rows[:, 2]
    assert x[0] == pytest.approx(x0) and x[-1] > 2 * SPAN2 + 0.9
    assert np.all(rows[:, 3] == 0), "the magnet touched a stop"
    dev = np.max(np.abs(gap - 0.005))
    on = (x > 0) & (x < 2 * SPAN2)
    print(f"two continuous spans at {v} m/s: largest |gap - 5 mm| {dev * 1e3:.3f} mm, largest deflection under the magnet {np.max(z[on]) * 1e3:.3f} mm")
    assert dev < 1.5e-3
    # The girder carried the magnet: deflected under it on both spans, nothing off them.
    assert np.max(z[on & (x < SPAN2)]) > 0.3e-3 and np.max(z[on & (x > SPAN2)]) > 0.3e-3
    assert np.all(z[x < 0] == 0) and np.all(z[x > 2 * SPAN2] == 0)


def test_one_girder_per_process(opensees_girder_fmu):
    """A second instance takes OpenSees' global model over: the first one's step then fails."""
    a = Slave("a", opensees_girder_fmu)
    b = Slave("b", opensees_girder_fmu)
    try:
        for s in (a, b):
            s.fmu.setupExperiment(startTime=0.0)
            s.fmu.enterInitializationMode()
            s.set("F", 70.0)
            s.fmu.exitInitializationMode()
        b.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-4)
        with pytest.raises(Exception):
            a.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-4)
    finally:
        for s in (a, b):
            try:
                s.fmu.terminate()
                s.fmu.freeInstance()
            except Exception:
                pass
