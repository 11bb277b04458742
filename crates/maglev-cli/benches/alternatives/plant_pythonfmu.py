"""The MaglevPlant of this repository written in Python and exported with pythonfmu: the
alternative a maglev researcher would otherwise write, for `maglev bench` only.

Same equations, parameters and integration as src/physics/rig.rs with the defaults of
modelDescription/MaglevPlant.toml: state [z_m, v_m, w, w', B]; magnet m1 z_m'' = m1 g - F +
F_magnet; one-mode track w'' = (F + F_track)/M - w1^2 w - 2 zeta w1 w' (eq 14); coil
N S B' = u - R i, i = 2 gap B / (mu0 N) (eq 5, 6); fitted force F = k1 B^2/(gap + k2)
(eq 21); classical RK4 with ceil(h/h_max) equal substeps, h_max = 1e-5 s; plastic contact at
gap_min (pole faces on the track) and gap_land (skids). Starts levitating in equilibrium
at gap0 = 5 mm.

    python plant_pythonfmu.py --build DIR     # writes DIR/PyMaglevPlant.fmu
"""

import math
import subprocess
import sys

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

MU0 = 4.0e-7 * math.pi
G = 9.81


class PyMaglevPlant(Fmi2Slave):
    author = "maglev-fmu benchmark"
    description = "Seed-000 rig (MaglevPlant) in Python, for the benchmark"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.F_track = 0.0
        self.F_magnet = 0.0
        self.gap = 0.0
        self.B = 0.0
        self.i = 0.0
        self.a_magnet = 0.0
        self.z_track = 0.0
        self.v_track = 0.0
        self.F_em = 0.0
        self.z_magnet = 0.0
        self.v_magnet = 0.0
        self.contact = 0
        # Parameters (MaglevPlant.toml defaults)
        self.m1, self.m2, self.N, self.R, self.S = 7.4, 2.66, 830.0, 3.3, 0.0019
        self.k1, self.k2 = 19.955073, 0.00135773
        self.k_t, self.zeta_t, self.phi1 = 20000.0, 0.02, 1.0 / math.sqrt(2.0)
        self.gap0, self.gap_min, self.gap_land, self.h_max = 0.005, 0.0005, 0.008, 1e-5
        for n in ("u", "F_track", "F_magnet"):
            self.register_variable(Real(n, causality=Fmi2Causality.input))
        for n in ("gap", "B", "i", "a_magnet", "z_track", "v_track", "F_em", "z_magnet", "v_magnet"):
            self.register_variable(Real(n, causality=Fmi2Causality.output))
        self.register_variable(Integer("contact", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.M = self.m2 / (2.0 * self.phi1 ** 2)
        self.w1 = math.sqrt(self.k_t / self.m2)
        f = self.m1 * G
        w = f / (self.M * self.w1 ** 2)
        b = math.sqrt(f * (self.gap0 + self.k2) / self.k1)
        self.x = [self.gap0 + w, 0.0, w, 0.0, b]
        self.mode = 0
        self._outputs()

    def _force(self, x):
        gap = max(x[0] - x[2], 1e-6)
        return self.k1 * x[4] * x[4] / (gap + self.k2)

    def _free_acc(self, x, f):
        a_m = G + (self.F_magnet - f) / self.m1
        a_w = (f + self.F_track) / self.M - self.w1 * self.w1 * x[2] - 2.0 * self.zeta_t * self.w1 * x[3]
        return a_m, a_w

    def _rhs(self, x, mode):
        gap = max(x[0] - x[2], 1e-6)
        f = self.k1 * x[4] * x[4] / (gap + self.k2)
        a_m, a_w = self._free_acc(x, f)
        if mode != 0:
            a = (self.m1 * G + self.F_magnet + self.F_track - self.M * (self.w1 ** 2 * x[2] + 2.0 * self.zeta_t * self.w1 * x[3])) / (self.m1 + self.M)
            a_m = a_w = a
        i = 2.0 * gap * x[4] / (MU0 * self.N)
        return [x[1], a_m, x[3], a_w, (self.u - self.R * i) / (self.N * self.S)]

    def _contact(self, x):
        gap = x[0] - x[2]
        eps = 1e-12
        f = self._force(x)
        a_m, a_w = self._free_acc(x, f)
        if gap <= self.gap_min + eps and x[1] - x[3] <= eps and a_m - a_w <= 0.0:
            return 1
        if gap >= self.gap_land - eps and x[1] - x[3] >= -eps and a_m - a_w >= 0.0:
            return 2
        return 0

    def _stops(self, x):
        gap = x[0] - x[2]
        if gap < self.gap_min:
            target, closing = self.gap_min, x[1] < x[3]
        elif gap > self.gap_land:
            target, closing = self.gap_land, x[1] > x[3]
        else:
            return
        d = target - gap
        m1, m2 = self.m1, self.M
        x[0] += d * m2 / (m1 + m2)
        x[2] -= d * m1 / (m1 + m2)
        if closing:
            v = (m1 * x[1] + m2 * x[3]) / (m1 + m2)
            x[1] = x[3] = v

    def _outputs(self):
        x = self.x
        f = self._force(x)
        a_m, _ = self._free_acc(x, f)
        if self.mode != 0:
            a_m = self._rhs(x, self.mode)[1]
        self.gap = x[0] - x[2]
        self.B = x[4]
        self.i = 2.0 * max(self.gap, 1e-6) * x[4] / (MU0 * self.N)
        self.a_magnet = a_m
        self.z_track, self.v_track, self.F_em = x[2], x[3], f
        self.z_magnet, self.v_magnet = x[0], x[1]
        self.contact = self.mode

    def do_step(self, current_time, step_size):
        n = max(1, math.ceil(step_size / self.h_max - 1e-9))
        dt = step_size / n
        x = self.x
        for _ in range(n):
            mode = self._contact(x)
            k1 = self._rhs(x, mode)
            k2 = self._rhs([x[j] + 0.5 * dt * k1[j] for j in range(5)], mode)
            k3 = self._rhs([x[j] + 0.5 * dt * k2[j] for j in range(5)], mode)
            k4 = self._rhs([x[j] + dt * k3[j] for j in range(5)], mode)
            x = [x[j] + dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]) for j in range(5)]
            self._stops(x)
        self.x = x
        self.mode = self._contact(x)
        self._outputs()
        return True


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--build":
        subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", __file__, "-d", sys.argv[2]], check=True, stdout=subprocess.DEVNULL)
        print("built 1")
    else:
        sys.exit(__doc__)
