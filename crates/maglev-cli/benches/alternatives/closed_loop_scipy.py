"""The MaglevPlant + LevitationController closed loop simulated the way a researcher would
without FMUs: the plant's ODE integrated with scipy's solve_ivp (RK45) over each sample
interval, the seed-000 controller in Python sampled at Ts with zero-order hold, exchanged
Jacobi-style exactly as the built-in master does (one sample of computation delay). For
`maglev bench` only.

Same equations and defaults as src/physics/rig.rs, src/control/*.rs and the interface
tables: fitted force (eq 21), coil (eq 5, 6), one-mode track (eq 14), feedback
linearization on the elastic track (eq 41-47) with the flux loop (eq 49-51), and the
five-state observer of the track states with bias (poles at -omega_obs, Ackermann).
The transient: levitating in equilibrium at 6 mm, set-point 5 mm. No contact occurs.

    python closed_loop_scipy.py SECONDS     # prints "wall_s X", "gap_end X", "rhs_evals N"
"""

import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

MU0 = 4.0e-7 * math.pi
G = 9.81
m1, m2, N, R, S = 7.4, 2.66, 830.0, 3.3, 0.0019
k1, k2 = 19.955073, 0.00135773
k_t, zeta, phi1 = 20000.0, 0.02, 1.0 / math.sqrt(2.0)
M = m2 / (2.0 * phi1 ** 2)
W1 = math.sqrt(k_t / m2)
TS, A_U, U_MAX, F_MAX, OMEGA_OBS = 1e-4, 500.0, 100.0, 400.0, 300.0
A1, A2, A3, A4 = 5e6, 4e5, 8200.0, 120.0
GAP0, GAP_REF = 0.006, 0.005


def force(b, gap):
    return k1 * b * b / (gap + k2)


def plant_rhs(t, x, u):
    gap = max(x[0] - x[2], 1e-6)
    f = k1 * x[4] * x[4] / (gap + k2)
    i = 2.0 * gap * x[4] / (MU0 * N)
    return [x[1], G - f / m1, x[3], f / M - W1 * W1 * x[2] - 2.0 * zeta * W1 * x[3], (u - R * i) / (N * S)]


def plant_outputs(x):
    gap = x[0] - x[2]
    f = force(x[4], max(gap, 1e-6))
    return gap, x[4], G - f / m1  # gap, B, a_magnet


class Controller:
    def __init__(self):
        A = np.zeros((5, 5))
        A[0, 1] = 1.0
        A[1, 4] = -1.0
        A[2, 3] = 1.0
        A[3, 2] = -W1 * W1
        A[3, 3] = -2.0 * zeta * W1
        c = np.array([1.0, 0.0, -1.0, 0.0, 0.0])
        O = np.vstack([c @ np.linalg.matrix_power(A, k) for k in range(5)])
        phi = np.linalg.matrix_power(A + OMEGA_OBS * np.eye(5), 5)
        self.L = (phi @ np.linalg.inv(O) @ np.eye(5)[:, 4]).tolist()
        self.A = A.tolist()
        self.x = None

    def sample(self, gap_m, b, a_m):
        gap = max(gap_m, 1e-6)
        f_hat = force(b, gap)
        if self.x is None:
            w = f_hat / (M * W1 * W1)
            self.x = [gap_m + w, 0.0, w, 0.0, 0.0]
        x = self.x
        e = gap_m - (x[0] - x[2])
        inp = [0.0, a_m, 0.0, f_hat / M, 0.0]
        self.x = [x[i] + TS * (inp[i] + self.L[i] * e + sum(self.A[i][j] * x[j] for j in range(5))) for i in range(5)]
        x1, x2, x3, x4 = self.x[0], self.x[1], self.x[2], self.x[3]
        cc = M / m1
        w2 = W1 * W1
        z = [x1 + cc * x3, x2 + cc * x4, G - cc * w2 * x3, -cc * w2 * x4]
        z1_ref = GAP_REF + (1.0 + cc) * m1 * G / (M * w2)
        v = A1 * (z[0] - z1_ref) + A2 * z[1] + A3 * z[2] + A4 * z[3]
        f_des = min(max(M * w2 * x3 + m1 * v / w2, 0.0), F_MAX)
        b_des = math.sqrt(f_des * (gap + k2) / k1)
        u = (2.0 * R * gap / (MU0 * N) + A_U) * b_des - A_U * b
        return min(max(u, -U_MAX), U_MAX)


def main(seconds):
    f0 = m1 * G
    w0 = f0 / (M * W1 * W1)
    x = [GAP0 + w0, 0.0, w0, 0.0, math.sqrt(f0 * (GAP0 + k2) / k1)]
    ctrl = Controller()
    # Initialization: the controller's output from the initial measurements (not committed).
    probe = Controller()
    u = probe.sample(*plant_outputs(x))
    n = int(round(seconds / TS))
    evals = 0
    t0 = time.perf_counter()
    for k in range(n):
        t = k * TS
        meas = plant_outputs(x)          # Jacobi: both read at t_k
        u_next = ctrl.sample(*meas)      # the controller's sample at t_k, output at t_k+1
        sol = solve_ivp(plant_rhs, (t, t + TS), x, method="RK45", rtol=1e-8, atol=1e-12, args=(u,))
        evals += sol.nfev
        x = sol.y[:, -1].tolist()
        u = u_next
    wall = time.perf_counter() - t0
    print("wall_s %.6f" % wall)
    print("gap_end %.12g" % plant_outputs(x)[0])
    print("rhs_evals %d" % evals)


if __name__ == "__main__":
    main(float(sys.argv[1]))
