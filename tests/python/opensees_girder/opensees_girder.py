"""A guideway girder from a real finite-element program: OpenSees (openseespy), exported with pythonfmu.

The girder is a 2D OpenSees model: ``n_spans`` spans of length ``L`` end to end, continuous
over the intermediate supports (one node shared by the spans there; ``n_spans = 1`` is the
single simply supported span), ``n_elements`` ``elasticBeamColumn`` elements per span
(Euler-Bernoulli, consistent mass ``-cMass``, mass per length ``rhoA``, bending stiffness ``EI``;
the axial degree of freedom is held at every node, the girder only bends), vertical supports
at both ends and at every intermediate support. Damping: OpenSees' own Rayleigh damping,
``C = alphaM M + betaK K`` with ``alphaM``, ``betaK`` giving the damping ratio ``zeta`` exactly at
the girder's eigenmodes ``mode_a`` and ``mode_b`` (from OpenSees' ``eigen``; between them the
damping is lower, above ``mode_b`` it grows with the frequency). (OpenSees' ``modalDamping``
diverged under a Newmark transient in a trial; Rayleigh damping behaves.)

Time stepping: one OpenSees transient step per ``fmi2DoStep``: ``integrator Newmark 0.5 0.25``
(average acceleration, unconditionally stable), ``algorithm Linear -factorOnce`` (the
girder is linear; the matrices are factorized once), the load pattern holding the load at the
step's end, ``t + h``. Newmark's trapezoidal rule then takes the load linear over the step
from the previous input to the current one, as GuidewayBeam's ``F_hold = 2``.

The load: the magnet's load ``F`` plus another load ``F_ext`` (a dropped weight), downward
positive, at ``x_load = x0 + V (t - t_start)`` along the girder; on the girder (``0 <= x_load <=
n_spans L``) it is shared between the two nodes of the element it stands on by the Hermite
shape functions (work-equivalent nodal forces and moments), off it (rigid approach and far
side) it acts on nothing. The outputs at the load are read back through the same shape
functions: ``z_load = w``, ``v_load = w_t + V w_x``, ``a_load = w_tt + 2 V w_xt + V^2 w_xx``
(0 off the girder); ``z_mid``, ``v_mid`` at the middle of the first span. Downward positive, SI
units (OpenSees' y axis points up: w = -u_y).

The interface is GuidewayBeam.fmu's (inputs F, F_ext; outputs z_load, v_load, a_load, z_mid,
v_mid, x_load), so a plant couples to it with the same connections (docs/coupling.md).

One girder per process: OpenSees keeps one global model per process (openseespy's
interpreter), and pythonfmu runs the FMU in the host's Python (load it from fmpy). A second
instance takes the model over; the first instance's steps then fail with fmi2Error (naming
this).

Build: ``python -m pythonfmu build -f opensees_girder.py -d OUTDIR`` gives
OUTDIR/OpenSeesGirder.fmu (openseespy must be installed where the FMU runs).
"""

from __future__ import annotations

import itertools

import numpy as np

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

_OWNER = None  # the instance whose model is OpenSees' global model
_IDS = itertools.count(1)


def hermite(xi: float, le: float):
    """Hermite cubic shape functions at xi in [0, 1] of an element of length le, and their first
    and second x-derivatives, for the DOFs (u1, theta1, u2, theta2)."""
    n = np.array([1 - 3 * xi**2 + 2 * xi**3, le * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3, le * (-(xi**2) + xi**3)])
    dn = np.array([(-6 * xi + 6 * xi**2) / le, 1 - 4 * xi + 3 * xi**2, (6 * xi - 6 * xi**2) / le, -2 * xi + 3 * xi**2])
    ddn = np.array([(-6 + 12 * xi) / le**2, (-4 + 6 * xi) / le, (6 - 12 * xi) / le**2, (-2 + 6 * xi) / le])
    return n, dn, ddn


def rayleigh_coefficients(zeta: float, w_a: float, w_b: float):
    """alphaM, betaK of C = alphaM M + betaK K with damping ratio zeta at w_a and w_b [rad/s]:
    zeta(w) = alphaM/(2 w) + betaK w/2."""
    return 2 * zeta * w_a * w_b / (w_a + w_b), 2 * zeta / (w_a + w_b)


def build_girder(ops, ei, rho_a, span, n_spans, n_elements, n_eigen):
    """The girder in OpenSees' global model (wiped first): nodes every span/n_elements, the
    axial DOF held everywhere, vertical supports at every span end, elasticBeamColumn elements
    with consistent mass. Returns its first n_eigen natural frequencies [rad/s]."""
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    le = span / n_elements
    for i in range(n_elements * n_spans + 1):
        ops.node(i + 1, i * le, 0.0)
        ops.fix(i + 1, 1, 1 if i % n_elements == 0 else 0, 0)
    ops.geomTransf("Linear", 1)
    for e in range(n_elements * n_spans):
        ops.element("elasticBeamColumn", e + 1, e + 1, e + 2, 1.0, 1.0, ei, 1, "-mass", rho_a, "-cMass")
    return np.sqrt(np.array(ops.eigen(n_eigen)))


class OpenSeesGirder(Fmi2Slave):
    author = "maglev-fmu tests"
    description = (
        "Girder continuous over n_spans spans, OpenSees elasticBeamColumn elements, Rayleigh damping, "
        "Newmark transient stepped once per fmi2DoStep, fixed or moving point load (pythonfmu; one instance per process)"
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # parameters: the seed-000 rig as a girder (GuidewayBeam's defaults), at midspan
        self.EI = 205.31964509368674
        self.rhoA = 2.66
        self.L = 1.0
        self.n_spans = 1
        self.n_elements = 20
        self.zeta = 0.02
        self.mode_a = 1
        self.mode_b = 3
        self.x0 = 0.5
        self.V = 0.0
        self.start_in_equilibrium = True
        # inputs
        self.F = 0.0
        self.F_ext = 0.0
        self._id = next(_IDS)
        self._built = None  # parameters and load the model was built with
        self._t0 = None
        self._t = 0.0
        self._running = False
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        for name in ("EI", "rhoA", "L", "zeta", "x0", "V"):
            self.register_variable(Real(name, **fixed))
        for name in ("n_spans", "n_elements", "mode_a", "mode_b"):
            self.register_variable(Integer(name, **fixed))
        self.register_variable(Boolean("start_in_equilibrium", **fixed))
        self.register_variable(Real("F", causality=Fmi2Causality.input))
        self.register_variable(Real("F_ext", causality=Fmi2Causality.input))
        out = dict(causality=Fmi2Causality.output)
        for k, name in enumerate(("z_load", "v_load", "a_load", "z_mid", "v_mid", "x_load")):
            self.register_variable(Real(name, getter=lambda k=k: self._outputs()[k], **out))

    # ---- the OpenSees model ----

    def _ops(self):
        import openseespy.opensees as ops

        if _OWNER is not None and _OWNER != self._id and self._built is not None:
            raise RuntimeError("OpenSeesGirder: another instance took OpenSees' global model over (one girder per process)")
        return ops

    def _check(self):
        if not (self.EI > 0 and self.rhoA > 0 and self.L > 0):
            raise ValueError(f"OpenSeesGirder: need EI > 0, rhoA > 0, L > 0 (got {self.EI}, {self.rhoA}, {self.L})")
        if not (1 <= self.n_spans <= 20 and 1 <= self.n_elements <= 200):
            raise ValueError(f"OpenSeesGirder: n_spans = {self.n_spans} must be 1 to 20, n_elements = {self.n_elements} 1 to 200")
        if not (0.0 <= self.zeta < 1.0):
            raise ValueError(f"OpenSeesGirder: zeta = {self.zeta} must be in [0, 1)")
        if not (1 <= self.mode_a < self.mode_b <= 20):
            raise ValueError(f"OpenSeesGirder: need 1 <= mode_a < mode_b <= 20 (got {self.mode_a}, {self.mode_b})")

    def _build(self, force):
        """Build the girder in OpenSees' global model, statically deflected under force [N] at x0
        (or at rest), and set up the transient analysis."""
        global _OWNER
        self._check()
        import openseespy.opensees as ops

        ne, ns = int(self.n_elements), int(self.n_spans)
        self._ne_total, self._le = ne * ns, float(self.L) / ne
        w = build_girder(ops, float(self.EI), float(self.rhoA), float(self.L), ns, ne, int(self.mode_b))
        _OWNER = self._id
        self.omega = w
        self.alpha_m, self.beta_k = rayleigh_coefficients(float(self.zeta), w[int(self.mode_a) - 1], w[int(self.mode_b) - 1])
        ops.rayleigh(self.alpha_m, self.beta_k, 0.0, 0.0)
        ops.timeSeries("Constant", 1)
        self._x = float(self.x0)
        self._apply(force, self._x)
        ops.constraints("Plain")
        ops.numberer("RCM")
        ops.system("BandGeneral")
        if self.start_in_equilibrium and force != 0.0 and self._on(self._x):
            ops.test("NormDispIncr", 1e-12, 10)
            ops.algorithm("Linear")
            ops.integrator("LoadControl", 1.0)
            ops.analysis("Static")
            if ops.analyze(1) != 0:
                raise RuntimeError("OpenSeesGirder: the static analysis failed")
            ops.loadConst("-time", 0.0)
            ops.wipeAnalysis()
            ops.constraints("Plain")
            ops.numberer("RCM")
            ops.system("BandGeneral")
        ops.algorithm("Linear", "-factorOnce")
        ops.integrator("Newmark", 0.5, 0.25)
        ops.analysis("Transient")

    def _on(self, x):
        return 0.0 <= x <= self.n_spans * self.L

    def _element(self, x):
        """Element (0-based) under x on the girder and the local coordinate xi in [0, 1]."""
        e = min(max(int(x // self._le), 0), self._ne_total - 1)
        return e, (x - e * self._le) / self._le

    def _apply(self, force, x):
        """The load pattern: force [N, down] at x shared between the nodes of its element."""
        import openseespy.opensees as ops

        try:
            ops.remove("loadPattern", 1)
        except Exception:  # pragma: no cover - the first time there is none
            pass
        ops.pattern("Plain", 1, 1)
        if self._on(x) and force != 0.0:
            e, xi = self._element(x)
            n, _, _ = hermite(xi, self._le)
            ops.load(e + 1, 0.0, -force * n[0], -force * n[1])
            ops.load(e + 2, 0.0, -force * n[2], -force * n[3])

    def _read(self, x):
        """(w, w_t + V w_x, w_tt + 2 V w_xt + V^2 w_xx) at x, downward positive."""
        import openseespy.opensees as ops

        if not self._on(x):
            return 0.0, 0.0, 0.0
        e, xi = self._element(x)
        n, dn, ddn = hermite(xi, self._le)
        nodes = (e + 1, e + 2)
        d = np.array([ops.nodeDisp(k, j) for k in nodes for j in (2, 3)])
        v = np.array([ops.nodeVel(k, j) for k in nodes for j in (2, 3)])
        a = np.array([ops.nodeAccel(k, j) for k in nodes for j in (2, 3)])
        V = float(self.V)
        return -(n @ d), -(n @ v + V * (dn @ d)), -(n @ a + 2 * V * (dn @ v) + V * V * (ddn @ d))

    def _outputs(self):
        try:
            if not self._running:
                # Initialization mode: the girder as it starts under the current inputs.
                key = self._key(self.F + self.F_ext)
                if self._built != key:
                    self._build(self.F + self.F_ext)
                    self._built = key
            self._ops()
            z, vz, az = self._read(self._x)
            zm, vm, _ = self._read(0.5 * self.L)
            return (float(z), float(vz), float(az), float(zm), float(vm), float(self._x))
        except Exception as e:  # a getter must not raise into the C layer without a message
            self.log(f"OpenSeesGirder: {e}")
            raise

    def _key(self, force):
        return (self.EI, self.rhoA, self.L, self.n_spans, self.n_elements, self.zeta, self.mode_a, self.mode_b, self.x0, self.V, self.start_in_equilibrium, force)

    # ---- FMI ----

    def exit_initialization_mode(self):
        key = self._key(self.F + self.F_ext)
        if self._built != key:
            self._build(self.F + self.F_ext)
            self._built = key
        self._running = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        import openseespy.opensees as ops

        try:
            self._ops()
        except RuntimeError as e:
            self.log(str(e))
            return False
        if self._t0 is None:
            self._t0 = current_time
        t_end = current_time + step_size - self._t0
        self._x = float(self.x0 + self.V * t_end)
        self._apply(self.F + self.F_ext, self._x)
        if ops.analyze(1, step_size) != 0:
            self.log(f"OpenSeesGirder: the transient step at t = {current_time} s failed")
            return False
        z, _, _ = self._read(self._x)
        return bool(np.isfinite(z))
