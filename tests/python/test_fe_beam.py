"""A guideway model this project did not export: a finite-element girder built with pythonfmu.

tests/python/fe_beam/fe_beam.py (Hermite cubic elements, consistent mass, modal damping) is
exported with ``pythonfmu build`` and coupled to the Rust plant and controller exactly as
GuidewayBeam.fmu is (plant.F_load -> beam.F, beam.z_load/v_load/a_load -> plant.z/v/a_track_in),
in two masters: a Jacobi master over fmpy's FMU2Slave and libcosim (libcosimpy).

Checked against independent expectations:
- the FE model's first three natural frequencies against (i pi/L)^2 sqrt(EI/rhoA) (eq 10),
  from its eigenvalues and, as a black box, from the exported FMU's free vibration;
- in the weight-drop scenario the FE girder and GuidewayBeam.fmu (5 and 10 modes) give gap
  trajectories within 2 % of the peak gap deviation of each other, in fmpy and in libcosim;
- fmpy and libcosim give the same trajectory for the FE system.

The weight-drop system: the 2 m girder of the crossing scenario (19.6 kg, first mode at the
rig's 13.8 Hz, the magnet's weight deflects midspan by 1 mm), the magnet levitating at
midspan, the feedback-linearization controller designed for the girder's first mode there
(m2 = rhoA L, k_t = m2 omega1^2, phi1 = 1); 0.6 kg dropped from 70 mm onto the track at the
magnet at t = 0.05 s (0.70 N s, then its weight, on the girder's F_ext), 0.5 s simulated.
(On the 1 m rig-as-girder with the magnet at L/4 the girder's second mode, 55 Hz, has full
participation there, and with it the one-mode controller lets the magnet hit the track in the
weight drop: GuidewayBeam.fmu shows it from n_modes = 2 on, see docs/coupling.md.)
"""

from __future__ import annotations

import math
import sys

import fmpy
import numpy as np
import pytest
from scipy.optimize import least_squares

from conftest import REPO_ROOT
from cosim_helpers import run_fmpy, run_libcosim, weight_drop_force

sys.path.insert(0, str(REPO_ROOT / "tests" / "python" / "fe_beam"))
import fe_beam  # noqa: E402  (the FE model's own functions, for the eigenvalue check)

# The 2 m girder (crates/maglev-cli/src/crossing.rs girder()): omega1 = sqrt(20000/2.66) rad/s.
OMEGA1 = math.sqrt(20000.0 / 2.66)
SPAN = 2.0
RHO_A = 9.8
EI = OMEGA1**2 * RHO_A * (SPAN / math.pi) ** 4
M2 = RHO_A * SPAN
N_ELEMENTS = 20
H = 1e-4
T_DROP = 0.05
T_END = 0.5


def analytic_omega(i, ei=EI, rho_a=RHO_A, span=SPAN):
    """Eq (10): omega_i = (i pi/L)^2 sqrt(EI/rhoA)."""
    return (i * math.pi / span) ** 2 * math.sqrt(ei / rho_a)


@pytest.mark.parametrize(
    "ei,rho_a,span",
    [(EI, RHO_A, SPAN), (205.31964509368674, 2.66, 1.0)],
    ids=["2m-girder", "1m-rig-girder"],
)
def test_fe_eigenfrequencies_match_eq10(ei, rho_a, span):
    w, _ = fe_beam.natural_frequencies(ei, rho_a, span, N_ELEMENTS)
    for i in (1, 2, 3):
        err = w[i - 1] / analytic_omega(i, ei, rho_a, span) - 1.0
        assert abs(err) < 0.005, f"mode {i}: FE {w[i - 1]:.4f} rad/s, eq (10) {analytic_omega(i, ei, rho_a, span):.4f} rad/s ({100 * err:+.4f} %)"


def fitted_frequencies(t, y, guesses):
    """Frequencies [rad/s] of a sum of undamped sinusoids: variable projection (amplitudes by
    linear least squares), nonlinear least squares over the frequencies from the guesses."""

    y = y / np.max(np.abs(y))  # unit scale, so that the tolerances mean something

    def basis(w):
        return np.column_stack([f(wi * t) for wi in w for f in (np.cos, np.sin)])

    def resid(w):
        a = basis(w)
        coef, *_ = np.linalg.lstsq(a, y, rcond=None)
        return a @ coef - y

    w0 = np.asarray(guesses, dtype=float)
    sol = least_squares(resid, w0, x_scale=w0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return np.sort(sol.x)


def spectrum_peaks(t, y, n, f_min):
    """The n largest local maxima [rad/s] of the Hann-windowed, zero-padded spectrum above f_min Hz."""
    dt = t[1] - t[0]
    nfft = 1 << 18
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(len(y)), nfft))
    f = np.fft.rfftfreq(nfft, dt)
    is_peak = (spec[1:-1] > spec[:-2]) & (spec[1:-1] > spec[2:]) & (f[1:-1] > f_min)
    idx = np.nonzero(is_peak)[0] + 1
    best = idx[np.argsort(spec[idx])[::-1][:n]]
    return np.sort(2 * np.pi * f[best])


def test_fe_fmu_free_vibration_has_the_eq10_frequencies(fe_beam_fmu):
    """Black box: an impulse at x0 = 0.2 L on the undamped FE girder FMU (run by fmpy); the
    first three frequencies in z_load (fitted to the response) match eq (10) within 0.5 %."""
    h, t_end, impulse = 1e-4, 0.6, 0.05  # N s, one step of F = impulse/h
    rows = run_fmpy(
        {"beam": fe_beam_fmu},
        {"beam": {"EI": EI, "rhoA": RHO_A, "L": SPAN, "n_elements": N_ELEMENTS, "zeta": 0.0, "x0": 0.2 * SPAN, "start_in_equilibrium": 0}},
        [],
        t_end,
        h,
        lambda t: {"beam.F": impulse / h if t < 0.5 * h else 0.0},
        ["beam.z_load"],
    )
    t, z = rows[1:, 0], rows[1:, 1]
    assert np.all(np.isfinite(z)) and np.max(np.abs(z)) > 1e-6
    # Modes 1-4, 6, 7, ... carry the response at 0.2 L (mode 5 has a node there): fit six
    # sinusoids, started from the six largest spectral peaks.
    guesses = spectrum_peaks(t, z, 6, 5.0)
    assert len(guesses) == 6
    w = fitted_frequencies(t, z, guesses)
    for i in (1, 2, 3):
        err = w[i - 1] / analytic_omega(i) - 1.0
        assert abs(err) < 0.005, f"mode {i}: {w[i - 1] / (2 * math.pi):.4f} Hz from the response, eq (10) {analytic_omega(i) / (2 * math.pi):.4f} Hz"


def fe_params():
    return {"EI": EI, "rhoA": RHO_A, "L": SPAN, "n_elements": N_ELEMENTS, "zeta": 0.02, "x0": 0.5 * SPAN}


def modal_params(n_modes):
    return {"EI": EI, "rhoA": RHO_A, "L": SPAN, "n_modes": n_modes, "zeta": 0.02, "x0": 0.5 * SPAN, "V": 0.0, "F_hold": 0}


def system(plant_fmu, controller_fmu, beam_path, beam_params):
    fmus = {"plant": plant_fmu, "beam": beam_path, "controller": controller_fmu}
    params = {
        "plant": {"track_model": 2},
        "beam": beam_params,
        # FL designed for the girder's first mode at midspan (eq 14: M = m2/2).
        "controller": {"m2": M2, "k_t": M2 * OMEGA1**2, "phi1": 1.0, "zeta_t": 0.02},
    }
    connections = [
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
    return fmus, params, connections


def drop(t):
    return {"beam.F_ext": weight_drop_force(t, T_DROP)}


RECORD = ["plant.gap", "beam.z_load", "plant.contact"]

_runs = {}


def weight_drop(master, plant_fmu, controller_fmu, beam_path, beam_params, key):
    if key not in _runs:
        run = run_fmpy if master == "fmpy" else run_libcosim
        _runs[key] = run(*system(plant_fmu, controller_fmu, beam_path, beam_params), T_END, H, drop, RECORD)
    return _runs[key]


def check_agreement(gap_a, gap_b, what):
    peak = np.max(np.abs(gap_a - 0.005))
    diff = np.max(np.abs(gap_a - gap_b))
    assert peak > 2e-4, f"{what}: the weight drop moved the gap by only {peak * 1e6:.1f} um"
    assert diff <= 0.02 * peak, f"{what}: gap differs by {diff * 1e6:.2f} um, {100 * diff / peak:.3f} % of the peak deviation {peak * 1e6:.1f} um (limit 2 %)"
    return diff, peak


@pytest.mark.parametrize("n_modes", [5, 10])
def test_fe_girder_matches_guideway_beam_in_fmpy(plant_fmu, controller_fmu, beam_fmu, fe_beam_fmu, n_modes):
    fe = weight_drop("fmpy", plant_fmu, controller_fmu, fe_beam_fmu, fe_params(), ("fmpy", "fe"))
    modal = weight_drop("fmpy", plant_fmu, controller_fmu, beam_fmu, modal_params(n_modes), ("fmpy", n_modes))
    assert np.all(fe[:, 3] == 0) and np.all(modal[:, 3] == 0), "the magnet touched a stop"
    # Same initial static deflection under the magnet's weight (to the modal truncation).
    assert fe[0, 2] == pytest.approx(modal[0, 2], rel=2e-3)
    check_agreement(modal[:, 1], fe[:, 1], f"FE girder vs GuidewayBeam ({n_modes} modes), fmpy")


def test_fe_girder_in_libcosim_matches_guideway_beam_and_fmpy(plant_fmu, controller_fmu, beam_fmu, fe_beam_fmu):
    cosim = weight_drop("libcosim", plant_fmu, controller_fmu, fe_beam_fmu, fe_params(), ("libcosim", "fe"))
    fe = weight_drop("fmpy", plant_fmu, controller_fmu, fe_beam_fmu, fe_params(), ("fmpy", "fe"))
    modal = weight_drop("fmpy", plant_fmu, controller_fmu, beam_fmu, modal_params(10), ("fmpy", 10))
    # libcosim rows are after each step (t = h, 2h, ...): fmpy rows 1..n.
    assert cosim.shape[0] == fe.shape[0] - 1
    assert np.allclose(cosim[:, 0], fe[1:, 0], atol=1e-12)
    assert np.all(cosim[:, 3] == 0)
    check_agreement(modal[1:, 1], cosim[:, 1], "FE girder in libcosim vs GuidewayBeam (10 modes)")
    # Two Jacobi masters with the same call order: the same trajectory.
    assert np.max(np.abs(cosim[:, 1] - fe[1:, 1])) < 1e-9

