"""Side-by-side benchmark: pantors against Exudyn on the paper's 2-span trolley wire.

Builds the seed case (``paper2013``: 2 spans of 50 m, 10 holders per span, the 3-mass
pantograph of Table 2, penalty contact k_c = 39 kN/m, c_c = 120 N s/m, 54 N static
uplift) in both simulators with the same mesh, time step and contact law, runs both in
this process on one thread, and prints their wall times, real-time factors, the time
ratio and the contact-force statistics with their relative differences.

Exudyn is optional: it is not a dependency of pantors. Install it next to pantors
(``pip install exudyn``). When it is missing the script prints a ``skipped`` line and
exits with code 0 (``--require-exudyn`` makes that exit code 3 instead).

Usage::

    python benchmarks/compare_exudyn.py                       # 0.25 m, 300 km/h, dt 1e-4
    python benchmarks/compare_exudyn.py --element-length 0.5 --json out.json

How the case is built in Exudyn (items of Exudyn's Python interface)
--------------------------------------------------------------------
* **Wire**: ``ObjectANCFCable2D`` elements on ``NodePoint2DSlope1`` nodes, the same node
  layout as pantors (equal elements between supports and holders). Tension by a balance
  weight as in pantors: the element's stress-free length ``physicsLength`` is the mesh
  length divided by ``1 + T/(EA)``, the nodes start on the straight, uniformly stretched
  line, the first node is pinned (x and z), the last one has z fixed and the constant
  load T along x (``LoadCoordinate``), the intermediate support fixes z
  (``ObjectConnectorCoordinate`` to ground). EA, EI, rho*A from Table 1; Kelvin-Voigt
  damping as ``physicsAxialDamping = D*A`` and ``physicsBendingDamping = D*I``; gravity as
  ``LoadMassProportional`` on every element.
* **Holders**: ``ObjectConnectorCoordinateSpringDamper`` between ground and the node's z,
  k = 5 kN/m, c = 0, with the offset that gives the preload at z = 0, exactly the linear
  vertical link of pantors. The preloads are pantors' (``ancf::presets``): the reactions of
  rigid holders with the wire at its design height. A first Exudyn model, the wire alone
  held at z = 0 by an ``ObjectConnectorCoordinate`` at every holder and support, is solved
  statically under gravity and the connectors' forces are the preloads (about 62-63 N
  next to a support, 82.3-82.6 N elsewhere; they agree with pantors' holder forces at t = 0
  to 1e-3 N). The static wire therefore sits at z = 0 at every holder in both.
* **Pantograph**: three ``ObjectMass1D`` on ``Node1D`` (vertical displacements), joined by
  ``ObjectConnectorCoordinateSpringDamper`` (k1, c1 and k2, c2); the frame on k3, c3 to
  ground and the static uplift 54 N as a ``LoadCoordinate``.
* **Contact**: the moving contact point is a point ``NodePoint2D`` (with a 1 g mass) held
  on the wire by Exudyn's ``ObjectJointSliding2D`` (it slides from element to element);
  its x is driven at the train speed by a velocity-level ``ObjectConnectorCoordinate``
  (x(t) = x_start + v t). The strip presses on it through ``ObjectContactCoordinate``, a
  unilateral penalty spring-damper on the z coordinates: gap g = z_wire(x_c) - y_strip,
  force k_c*(-g) + c_c*(-dg/dt) while g < 0. This is pantors' contact law (eq. 1 of the
  paper) on the exact cubic geometry of the deformed wire, with the total (convective)
  rate, because the point moves along the wire. Exudyn's built-in circle/cable contacts
  (``ObjectContactFrictionCircleCable2D``, ``GeneralContact.AddANCFCable``) were not used:
  the first sums a penalty force per straight contact segment, so near each segment end
  two segments both see the penetration and the force doubles there (and the cable is a
  polygon); the second integrates a penalty pressure over the penetrated arc, a
  Hertz-like law ~ delta^1.5 rather than the linear k_c*delta.
* **Solver**: ``exu.SolveDynamic`` with the implicit generalized-alpha solver,
  the same spectral radius as pantors (rho_inf = 0.8), the same dt, relative tolerance
  1e-8, Exudyn's (default) modified Newton, sparse LU (``EigenSparse``), one thread.
* **Start**: both start at rest from the static equilibrium with the pantograph pressing
  at x_start (pantors' own procedure: its frame spring is referred to the mean static frame
  height along the run, so its static contact force at x_start differs from 54 N; that
  static solve has a zero contact rate). Exudyn solves its statics with the frame spring
  left out and the frame pushed with pantors' *static* contact force at t = 0, the spring
  part k_c*(y_strip - z_wire) of its state at t = 0 (56.4 N at x = 0), then refers its
  frame spring so that, with the 54 N uplift, the same force acts at t = 0: the same
  initial state up to the two wire models. The contact point starts moving at the train
  speed with the vertical velocity V*dz/dx of the static wire (the sliding joint's
  velocity constraint), so the contact rate at t = 0 has the convective part c_c*V*dz/dx
  in both; the f(0) printed by both (64.9 N at x = 0) includes it. (pantors' recorded
  f(0) is not a static force: using it as the static force, as this script did until the
  static solves got a zero contact rate, lifted Exudyn's frame reference by 15 mm.)

What differs (Exudyn-only, could not be matched exactly)
--------------------------------------------------------
* **Rayleigh damping** of the wire (``wire.rayleigh_alpha``, ``wire.rayleigh_beta``) is 0
  in the preset and not built in Exudyn; the script stops if the preset sets it. (In
  Exudyn the mass-proportional part could be a damper to ground per node; the
  stiffness-proportional part with pantors' static tangent K is not Kelvin-Voigt damping
  of the element and has no ``ANCFCable2D`` parameter.)
* **Air drag** (0.5 rho_f C_D d |zdot| zdot per length) has no built-in in Exudyn without
  a Python user function called per element and evaluation; it is switched off in *both*
  (``wire.drag_coefficient = 0`` in pantors). It is ~1e-4 N/m at the wire's speeds.
* **Body vibration** (the preset's default is the PSD roof motion) is off in both
  (``body_vibration.kind = "none"``): the comparison is of the wire, contact and
  pantograph models; the roof motion is an input that Exudyn would need as a Python
  offset user function replaying pantors' signal.
* **Tension clipping**: pantors zeroes the contact force when k_c*delta + c_c*ddelta/dt
  < 0 while delta > 0 (no tension); Exudyn's ``ObjectContactCoordinate`` applies
  k_c*delta + c_c*ddelta/dt whenever the gap is closed. The figures count a sample as
  loss of contact when the reported force is <= 0 in both.
* **Contact point on the wire**: pantors evaluates the wire at the material point whose
  *current* x equals x_c; Exudyn's sliding joint finds it the same way (the contact node's
  x is driven), but with a 1 g point mass attached and the joint force normal to the wire.
* **Element details**: Exudyn's ANCFCable2D integrates axial and bending terms with its
  own Gauss rules (pantors: 5 points for both) and its curvature normalisation may differ
  by O(T/EA) = 8e-4 relative. Exudyn's contact switches by its discontinuous iteration
  (the gap is frozen during Newton and updated after it), pantors inside Newton.
* **Line end**: the run stops at x_end = 96 m by default (1.152 s at 300 km/h) in both, so
  the contact point never reaches the tensioned end node.

The statistics of both runs are taken on the same output grid (every
``--output-interval`` s, default 1 ms, the pantors default): contact-force mean, std, max,
min and the contact-loss ratio (share of samples with force <= 0). Timing: pantors' wall
and CPU time cover the whole ``run_case`` (build, static solves, dynamics); Exudyn's cover
``SolveDynamic`` only (its model building and static solve are printed separately). The
machine's load shows as wall time above CPU time; both are printed. Tested with Exudyn
1.13.6 (it uses the parameter names introduced in 1.12.258). See
``docs/exudyn_comparison.md`` for measured figures.
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import math
import os
import platform
import subprocess
import sys
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

# One thread for both, set before numpy / exudyn load their thread pools.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "RAYON_NUM_THREADS"):
    os.environ[_var] = "1"

import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

FloatArray = NDArray[np.float64]

#: Exit code when exudyn is missing and --require-exudyn is given.
EXIT_NO_EXUDYN = 3


@dataclass(frozen=True)
class Case:
    """The parameters both simulators use (the ``paper2013`` preset's values)."""

    speed_kmh: float
    element_length: float
    dt: float
    x_start: float
    x_end: float
    output_interval: float
    rho_inf: float
    tolerance: float
    span_length: float = 50.0
    n_spans: int = 2
    holders_per_span: int = 10
    diameter: float = 0.01549
    youngs_modulus: float = 130e9
    density: float = 8920.0
    damping_parameter: float = 3.239e7
    gravity: float = 9.8
    tension: float = 19600.0
    holder_stiffness: float = 5000.0
    holder_damping: float = 0.0
    masses: tuple[float, ...] = (12.0, 5.0, 10.38)
    stiffnesses: tuple[float, ...] = (32992.0, 14544.0, 611.85)
    dampings: tuple[float, ...] = (12.31, 0.11, 50.92)
    static_force: float = 54.0
    contact_stiffness: float = 39000.0
    contact_damping: float = 120.0

    @property
    def speed(self) -> float:
        return self.speed_kmh / 3.6

    @property
    def duration(self) -> float:
        return (self.x_end - self.x_start) / self.speed

    @property
    def n_steps(self) -> int:
        return max(1, math.ceil(self.duration / self.dt - 1e-9))

    @property
    def area(self) -> float:
        return math.pi * self.diameter**2 / 4.0

    @property
    def inertia(self) -> float:
        return math.pi * self.diameter**4 / 64.0

    @property
    def length(self) -> float:
        return self.span_length * self.n_spans

    def supports(self) -> list[float]:
        return [s * self.span_length for s in range(self.n_spans + 1)]

    def holders(self) -> list[float]:
        n = self.holders_per_span
        return [
            s * self.span_length + (i + 0.5) * self.span_length / n
            for s in range(self.n_spans)
            for i in range(n)
        ]

    def node_positions(self) -> list[float]:
        """Node x of the tensioned mesh, built like ``ancf::Model::new``."""
        breaks = sorted({*self.supports(), *self.holders()})
        nodes = [breaks[0]]
        for a, b in itertools.pairwise(breaks):
            n = max(1, math.ceil((b - a) / self.element_length - 1e-9))
            nodes.extend(a + (b - a) * k / n for k in range(1, n + 1))
        return nodes


@dataclass
class Figures:
    """Timing and contact-force statistics of one run."""

    name: str
    wall_time: float
    cpu_time: float
    setup_time: float | None
    realtime_factor: float
    steps: int
    newton_iterations_per_step: float | None
    mean: float
    std: float
    max: float
    min: float
    loss_ratio: float
    samples: int
    initial_force: float
    static_force_at_start: float | None = None


def statistics(force: FloatArray) -> dict[str, float]:
    """Mean, std, max, min and the contact-loss ratio (share of samples with f <= 0)."""
    f = np.maximum(force, 0.0)
    return {
        "mean": float(np.mean(f)),
        "std": float(np.std(f)),
        "max": float(np.max(f)),
        "min": float(np.min(f)),
        "loss_ratio": float(np.mean(force <= 0.0)),
        "samples": int(f.size),
    }


# --------------------------------------------------------------------------------------
# pantors
# --------------------------------------------------------------------------------------


def pantors_overrides(case: Case) -> dict[str, Any]:
    return {
        "x_start": case.x_start,
        "x_end": case.x_end,
        "wire.element_length": case.element_length,
        "wire.drag_coefficient": 0.0,
        "body_vibration.kind": "none",
        "solver.dt": case.dt,
        "solver.rho_inf": case.rho_inf,
        "solver.tolerance": case.tolerance,
        "output.interval": case.output_interval,
    }


def run_pantors(case: Case) -> tuple[Figures, FloatArray, FloatArray, FloatArray]:
    import pantors

    overrides = pantors_overrides(case)
    # Check that the preset still has the values the Exudyn model copies.
    cfg = pantors.build_config(case.speed_kmh, "none", overrides=overrides)
    wire, panto, contact = cfg["wire"], cfg["pantograph"], cfg["contact"]
    expected: dict[str, tuple[Any, Any]] = {
        f"wire.{k}": (wire[k], getattr(case, k))
        for k in (
            "span_length",
            "n_spans",
            "holders_per_span",
            "diameter",
            "youngs_modulus",
            "density",
            "damping_parameter",
            "gravity",
            "tension",
            "holder_stiffness",
            "holder_damping",
        )
    }
    expected.update(
        {
            # Not built in the Exudyn model: they must be off.
            "wire.holder_slack": (wire["holder_slack"], False),
            "wire.rayleigh_alpha": (wire["rayleigh_alpha"], 0.0),
            "wire.rayleigh_beta": (wire["rayleigh_beta"], 0.0),
            "pantograph.aero_coefficient": (panto["aero_coefficient"], 0.0),
            "pantograph.static_force": (panto["static_force"], case.static_force),
            "pantograph.masses": (tuple(panto["masses"]), case.masses),
            "pantograph.stiffnesses": (tuple(panto["stiffnesses"]), case.stiffnesses),
            "pantograph.dampings": (tuple(panto["dampings"]), case.dampings),
            "contact.stiffness": (contact["stiffness"], case.contact_stiffness),
            "contact.damping": (contact["damping"], case.contact_damping),
            "control.kind": (cfg["control"]["kind"], "none"),
            "trailing": (len(cfg.get("trailing") or []), 0),
        }
    )
    irregular = {k: v for k, v in wire.get("irregularity", {}).items() if k != "seed" and v}
    if irregular:
        expected["wire.irregularity"] = (irregular, {})
    for name, (got, want) in expected.items():
        if got != want:
            raise SystemExit(f"paper2013 changed: {name} = {got}, the benchmark expects {want}")

    t0 = time.perf_counter()
    c0 = time.process_time()
    with warnings.catch_warnings():
        # The core's advisory: 300 km/h is 77 % of the wave speed (above EN 50119's 70 %).
        warnings.simplefilter("ignore", pantors.PantorsWarning)
        result = pantors.run_case(case.speed_kmh, "none", overrides=overrides)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    t = np.asarray(result.channels["time"])
    f = np.asarray(result.channels["contact_force"])
    iters = result.channels.get("step_newton_iterations")
    per_step = float(np.mean(iters)) if iters is not None and len(iters) else None
    stats = statistics(f)
    fig = Figures(
        name="pantors",
        wall_time=wall,
        cpu_time=cpu,
        setup_time=None,
        realtime_factor=case.duration / wall,
        steps=case.n_steps,
        newton_iterations_per_step=per_step,
        initial_force=float(f[0]),
        **stats,
    )
    z = np.asarray(result.channels["wire_height_at_contact"])
    # The static contact force at t = 0: the penalty spring alone. pantors' start state is an
    # equilibrium at rest with a zero contact rate; the recorded f(0) also has the damper's
    # convective part c_c*V*dz/dx of the moving contact point (not a static force).
    strip = np.asarray(result.channels["strip_displacement"])
    fig.static_force_at_start = case.contact_stiffness * float(strip[0] - z[0])
    return fig, t, f, z


# --------------------------------------------------------------------------------------
# Exudyn
# --------------------------------------------------------------------------------------


class ExudynModel:
    """The seed case as an Exudyn multibody system (see the module docstring)."""

    def __init__(
        self, case: Case, start_force: float, holder_preloads: list[float] | None = None
    ) -> None:
        """The coupled model; without ``holder_preloads``, only the wire held rigidly at
        every holder, solved statically, to give them (``self.holder_preloads``)."""
        import exudyn as exu
        from exudyn import itemInterface as ei

        self.exu = exu
        self.case = case
        self.sc = exu.SystemContainer()
        mbs = self.sc.AddSystem()
        self.mbs = mbs
        c = case
        ea = c.youngs_modulus * c.area
        ei_ = c.youngs_modulus * c.inertia
        rho_a = c.density * c.area
        strain0 = c.tension / ea

        ground = mbs.AddNode(ei.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
        m_ground = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))

        def fix(node: int, coordinate: int) -> None:
            m = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=node, coordinate=coordinate))
            mbs.AddObject(ei.ObjectConnectorCoordinate(markerNumbers=[m_ground, m]))

        # Wire.
        xs = c.node_positions()
        nodes = [
            mbs.AddNode(
                ei.NodePoint2DSlope1(
                    referenceCoordinates=[x, 0.0, 1.0 + strain0, 0.0],
                    initialCoordinates=[0.0, 0.0, 0.0, 0.0],
                )
            )
            for x in xs
        ]
        self.elements: list[int] = []
        self.element_lengths: list[float] = []
        for i in range(len(nodes) - 1):
            length0 = (xs[i + 1] - xs[i]) / (1.0 + strain0)
            e = mbs.AddObject(
                ei.ObjectANCFCable2D(
                    nodeNumbers=[nodes[i], nodes[i + 1]],
                    length=length0,
                    massPerLength=rho_a,
                    axialStiffness=ea,
                    bendingStiffness=ei_,
                    axialDamping=c.damping_parameter * c.area,
                    bendingDamping=c.damping_parameter * c.inertia,
                    visualization=ei.VObjectANCFCable2D(show=False),
                )
            )
            self.elements.append(e)
            self.element_lengths.append(length0)
            m = mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=e))
            mbs.AddLoad(ei.LoadMassProportional(markerNumber=m, loadVector=[0.0, -c.gravity, 0.0]))

        def nearest(x: float) -> int:
            return int(np.argmin(np.abs(np.asarray(xs) - x)))

        fix(nodes[0], 0)
        fix(nodes[0], 1)
        for xsup in c.supports()[1:]:
            fix(nodes[nearest(xsup)], 1)
        m_end = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=nodes[-1], coordinate=0))
        mbs.AddLoad(ei.LoadCoordinate(markerNumber=m_end, load=c.tension))

        # Holders: preloaded with the reactions of rigid holders with the wire at its design
        # height (pantors' substructuring, ancf::presets): the wire alone, held at z = 0 at
        # every holder and support, is solved under gravity first; the holder reactions are
        # the preloads. (A holder next to a support carries ~62.6 N, the others ~82.4 N.)
        m_holders = [
            mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=nodes[nearest(xh)], coordinate=1))
            for xh in c.holders()
        ]
        if holder_preloads is None:
            held = [
                mbs.AddObject(ei.ObjectConnectorCoordinate(markerNumbers=[m_ground, m]))
                for m in m_holders
            ]
            mbs.Assemble()
            if not exu.SolveStatic(mbs, self.settings(dynamic=False)):
                raise RuntimeError("Exudyn static solve of the held wire failed")
            # The connector's force is its Lagrange multiplier, positive when the wire pulls
            # the holder down (it carries weight).
            holder_preloads = [
                float(mbs.GetObjectOutput(o, exu.OutputVariableType.Force)) for o in held
            ]
            self.holder_preloads = holder_preloads
            return
        self.holder_preloads = holder_preloads
        for m, r in zip(m_holders, holder_preloads, strict=True):
            mbs.AddObject(
                ei.ObjectConnectorCoordinateSpringDamper(
                    markerNumbers=[m_ground, m],
                    stiffness=c.holder_stiffness,
                    damping=c.holder_damping,
                    offset=r / c.holder_stiffness if c.holder_stiffness > 0 else 0.0,
                )
            )
        self.wire_nodes = nodes

        # Contact point: a point sliding on the wire, its x driven at the train speed.
        k_el = max(0, min(len(self.elements) - 1, int(np.searchsorted(xs, c.x_start) - 1)))
        xi_start = (c.x_start - xs[k_el]) / (1.0 + strain0)
        s_start = xi_start + sum(self.element_lengths[:k_el])
        self.k_el, self.xi_start = k_el, xi_start
        z_guess = 0.0
        self.n_point = mbs.AddNode(
            ei.NodePoint2D(referenceCoordinates=[c.x_start, z_guess], initialCoordinates=[0, 0])
        )
        mbs.AddObject(ei.ObjectMassPoint2D(nodeNumber=self.n_point, mass=1e-3))
        m_point = mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=self.n_point))
        sliding = [
            mbs.AddMarker(ei.MarkerBodyCable2DCoordinates(bodyNumber=e)) for e in self.elements
        ]
        offsets = np.concatenate([[0.0], np.cumsum(self.element_lengths[:-1])]).tolist()
        n_data = mbs.AddNode(
            ei.NodeGenericData(initialCoordinates=[float(k_el), s_start], numberOfDataCoordinates=2)
        )
        mbs.AddObject(
            ei.ObjectJointSliding2D(
                markerNumbers=[m_point, sliding[k_el]],
                slidingMarkerNumbers=sliding,
                slidingMarkerOffsets=offsets,
                nodeNumber=n_data,
                useClassicalFormulation=True,
            )
        )
        m_px = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.n_point, coordinate=0))
        m_pz = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.n_point, coordinate=1))
        # Static: x held at x_start; dynamic: dx/dt = v.
        self.o_hold = mbs.AddObject(ei.ObjectConnectorCoordinate(markerNumbers=[m_ground, m_px]))
        self.o_drive = mbs.AddObject(
            ei.ObjectConnectorCoordinate(
                markerNumbers=[m_ground, m_px],
                offset=c.speed,
                velocityLevel=True,
                activeConnector=False,
            )
        )

        # Pantograph: strip, head, frame (vertical displacements).
        self.panto_nodes = []
        markers = []
        for m in c.masses:
            n = mbs.AddNode(ei.Node1D(referenceCoordinates=[0.0], initialCoordinates=[0.0]))
            mbs.AddObject(
                ei.ObjectMass1D(
                    nodeNumber=n,
                    mass=m,
                    referenceRotation=[[0, -1, 0], [1, 0, 0], [0, 0, 1]],
                )
            )
            self.panto_nodes.append(n)
            markers.append(mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=n, coordinate=0)))
        for i in range(len(c.masses) - 1):
            mbs.AddObject(
                ei.ObjectConnectorCoordinateSpringDamper(
                    markerNumbers=[markers[i + 1], markers[i]],
                    stiffness=c.stiffnesses[i],
                    damping=c.dampings[i],
                )
            )
        self.o_frame = mbs.AddObject(
            ei.ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[m_ground, markers[-1]],
                stiffness=c.stiffnesses[-1],
                damping=c.dampings[-1],
                activeConnector=False,
            )
        )
        self.l_uplift = mbs.AddLoad(ei.LoadCoordinate(markerNumber=markers[-1], load=start_force))
        n_gap = mbs.AddNode(
            ei.NodeGenericData(initialCoordinates=[-1e-3], numberOfDataCoordinates=1)
        )
        self.o_contact = mbs.AddObject(
            ei.ObjectContactCoordinate(
                markerNumbers=[markers[0], m_pz],
                nodeNumber=n_gap,
                contactStiffness=c.contact_stiffness,
                contactDamping=c.contact_damping,
            )
        )
        self.start_force = start_force
        mbs.Assemble()
        # A starting guess for statics: pantograph seated on the straight wire.
        f0 = start_force
        y = f0 / c.contact_stiffness
        guess = [y]
        for k in c.stiffnesses[:-1]:
            y -= f0 / k
            guess.append(y)
        q = mbs.systemData.GetODE2Coordinates()
        for n, yi in zip(self.panto_nodes, guess, strict=True):
            q[mbs.GetNodeODE2Index(n)] = yi
        mbs.systemData.SetODE2Coordinates(q, configuration=exu.ConfigurationType.Initial)

    def settings(self, dynamic: bool) -> Any:
        exu = self.exu
        ss = exu.SimulationSettings()
        ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
        ss.parallel.numberOfThreads = 1
        ss.show.computationTime = False
        ss.show.statistics = False
        ss.solution.file.write = False
        ss.solution.sensors.writePeriod = self.case.output_interval
        if dynamic:
            ti = ss.timeIntegration
            ti.numberOfSteps = self.case.n_steps
            ti.endTime = self.case.n_steps * self.case.dt
            ti.generalizedAlpha.spectralRadius = self.case.rho_inf
            ti.generalizedAlpha.computeInitialAccelerations = True
            ti.newton.relativeTolerance = self.case.tolerance
            ti.verboseMode = 0
        else:
            st = ss.staticSolver
            st.newton.relativeTolerance = 1e-8
            st.newton.maxIterations = 50
            st.numberOfLoadSteps = 1
            st.verboseMode = 0
        return ss

    def solve_static(self) -> None:
        exu = self.exu
        mbs = self.mbs
        ok = exu.SolveStatic(mbs, self.settings(dynamic=False))
        if not ok:
            raise RuntimeError("Exudyn static solve failed")
        sd = mbs.systemData
        cur = exu.ConfigurationType.Current
        self.start = {
            "ode2": sd.GetODE2Coordinates(configuration=cur),
            "ode2_t": sd.GetODE2Coordinates_t(configuration=cur) * 0.0,
            "ae": sd.GetAECoordinates(configuration=cur),
            "data": sd.GetDataCoordinates(configuration=cur),
        }
        self.set_initial()

    def set_initial(self) -> None:
        """Sets the initial configuration to the static state (Assemble() resets it)."""
        sd = self.mbs.systemData
        ini = self.exu.ConfigurationType.Initial
        sd.SetODE2Coordinates(self.start["ode2"], configuration=ini)
        sd.SetODE2Coordinates_t(self.start["ode2_t"], configuration=ini)
        sd.SetAECoordinates(self.start["ae"], configuration=ini)
        sd.SetDataCoordinates(self.start["data"], configuration=ini)

    def switch_to_dynamics(self) -> None:
        """Frame spring on, referred so that with the 54 N uplift f(0) is unchanged."""
        mbs, c = self.mbs, self.case
        y_frame = self.coordinate(self.panto_nodes[-1])
        offset = y_frame - (c.static_force - self.start_force) / c.stiffnesses[-1]
        mbs.SetObjectParameter(self.o_frame, "offset", offset)
        mbs.SetObjectParameter(self.o_frame, "activeConnector", True)
        mbs.SetLoadParameter(self.l_uplift, "load", c.static_force)
        mbs.SetObjectParameter(self.o_hold, "activeConnector", False)
        mbs.SetObjectParameter(self.o_drive, "activeConnector", True)
        # Start with the contact point moving at the train speed along the wire at rest: its
        # vertical velocity is V*dz/dx (the sliding joint's velocity constraint), so that the
        # contact rate at t = 0 has the convective part c_c*V*dz/dx as in pantors.
        i_point = mbs.GetNodeODE2Index(self.n_point)
        self.start["ode2_t"][i_point] = c.speed
        self.start["ode2_t"][i_point + 1] = c.speed * self.wire_slope_at_start()
        self.set_initial()

    def wire_slope_at_start(self) -> float:
        """dz/dx of the static wire at x_start (central difference along the element)."""
        e = self.elements[self.k_el]
        length = self.element_lengths[self.k_el]
        h = 1e-4 * length
        a = min(max(self.xi_start - h, 0.0), length - 2 * h)
        pos = self.exu.OutputVariableType.Position
        p0 = np.asarray(self.mbs.GetObjectOutputBody(e, pos, localPosition=[a, 0.0, 0.0]))
        p1 = np.asarray(self.mbs.GetObjectOutputBody(e, pos, localPosition=[a + 2 * h, 0, 0]))
        return float((p1[1] - p0[1]) / (p1[0] - p0[0]))

    def coordinate(self, node: int, k: int = 0) -> float:
        q = self.mbs.systemData.GetODE2Coordinates()
        return float(q[self.mbs.GetNodeODE2Index(node) + k])

    def contact_force_now(self) -> float:
        q = self.mbs.systemData.GetODE2Coordinates()
        v = self.mbs.systemData.GetODE2Coordinates_t()
        i_s = self.mbs.GetNodeODE2Index(self.panto_nodes[0])
        i_p = self.mbs.GetNodeODE2Index(self.n_point) + 1
        delta = q[i_s] - q[i_p]
        rate = v[i_s] - v[i_p]
        c = self.case
        return c.contact_stiffness * delta + c.contact_damping * rate if delta > 0 else 0.0

    def run(self) -> tuple[float, float | None, FloatArray, FloatArray, FloatArray]:
        exu = self.exu
        mbs = self.mbs
        from exudyn import itemInterface as items

        sensors = [
            mbs.AddSensor(
                items.SensorNode(
                    nodeNumber=self.panto_nodes[0],
                    storeInternal=True,
                    outputVariableType=exu.OutputVariableType.Coordinates,
                )
            ),
            mbs.AddSensor(
                items.SensorNode(
                    nodeNumber=self.panto_nodes[0],
                    storeInternal=True,
                    outputVariableType=exu.OutputVariableType.Coordinates_t,
                )
            ),
            mbs.AddSensor(
                items.SensorNode(
                    nodeNumber=self.n_point,
                    storeInternal=True,
                    outputVariableType=exu.OutputVariableType.Position,
                )
            ),
            mbs.AddSensor(
                items.SensorNode(
                    nodeNumber=self.n_point,
                    storeInternal=True,
                    outputVariableType=exu.OutputVariableType.Velocity,
                )
            ),
        ]
        mbs.Assemble()
        self.set_initial()
        ss = self.settings(dynamic=True)
        t0 = time.perf_counter()
        c0 = time.process_time()
        ok = exu.SolveDynamic(
            mbs, ss, solverType=exu.DynamicSolverType.GeneralizedAlpha, showHints=False
        )
        wall = time.perf_counter() - t0
        self.cpu_time = time.process_time() - c0
        if not ok:
            raise RuntimeError("Exudyn dynamic solve failed")
        per_step: float | None = None
        solver = mbs.sys.get("dynamicSolver")
        if solver is not None:
            it = solver.it
            per_step = it.newtonStepsCount / max(1, it.currentStepIndex)
        ys = mbs.GetSensorStoredData(sensors[0])
        vs = mbs.GetSensorStoredData(sensors[1])
        pp = mbs.GetSensorStoredData(sensors[2])
        pv = mbs.GetSensorStoredData(sensors[3])
        t = ys[:, 0]
        delta = ys[:, 1] - pp[:, 2]
        rate = vs[:, 1] - pv[:, 2]
        c = self.case
        f = np.where(delta > 0, c.contact_stiffness * delta + c.contact_damping * rate, 0.0)
        return wall, per_step, t, f, pp[:, 2]


def run_exudyn(
    case: Case, start_force: float
) -> tuple[Figures, FloatArray, FloatArray, FloatArray]:
    t0 = time.perf_counter()
    preloads = ExudynModel(case, start_force).holder_preloads
    model = ExudynModel(case, start_force, preloads)
    model.solve_static()
    model.switch_to_dynamics()
    setup = time.perf_counter() - t0
    wall, per_step, t, f, height = model.run()
    stats = statistics(f)
    fig = Figures(
        name="exudyn",
        wall_time=wall,
        cpu_time=model.cpu_time,
        setup_time=setup,
        realtime_factor=case.duration / wall,
        steps=case.n_steps,
        newton_iterations_per_step=per_step,
        initial_force=float(f[0]),
        **stats,
    )
    return fig, t, f, height


# --------------------------------------------------------------------------------------
# Main
# --------------------------------------------------------------------------------------


def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            check=True,
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def rel(a: float, b: float) -> float:
    """Relative difference (b - a) / |a| (nan when a is 0)."""
    return (b - a) / abs(a) if a != 0 else float("nan")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--element-length", type=float, default=0.25, help="m (default 0.25)")
    p.add_argument("--speed", type=float, default=300.0, help="km/h (default 300)")
    p.add_argument("--dt", type=float, default=1e-4, help="s (default 1e-4)")
    p.add_argument("--x-start", type=float, default=0.0, help="m (default 0)")
    p.add_argument("--x-end", type=float, default=96.0, help="m (default 96)")
    p.add_argument("--output-interval", type=float, default=1e-3, help="s (default 1e-3)")
    p.add_argument("--json", type=Path, help="write the figures to this JSON file")
    p.add_argument(
        "--require-exudyn",
        action="store_true",
        help=f"exit with code {EXIT_NO_EXUDYN} (not 0) when exudyn is not installed",
    )
    p.add_argument("--skip-exudyn", action="store_true", help="run pantors only")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    have_exudyn = importlib.util.find_spec("exudyn") is not None
    if not have_exudyn and not args.skip_exudyn:
        print("skipped: exudyn is not installed (pip install exudyn to run this comparison)")
        return EXIT_NO_EXUDYN if args.require_exudyn else 0
    from pantors import _core  # noqa: F401  (fail early without the compiled core)

    case = Case(
        speed_kmh=args.speed,
        element_length=args.element_length,
        dt=args.dt,
        x_start=args.x_start,
        x_end=args.x_end,
        output_interval=args.output_interval,
        rho_inf=0.8,
        tolerance=1e-8,
    )
    print(
        f"case: paper2013 trolley wire, {case.speed_kmh:g} km/h, x {case.x_start:g}-"
        f"{case.x_end:g} m ({case.duration:.4g} s simulated), element {case.element_length:g} m "
        f"({len(case.node_positions()) - 1} elements), dt {case.dt:g} s ({case.n_steps} steps), "
        f"rho_inf {case.rho_inf:g}; pantors commit {git_commit()}"
    )
    p_fig, p_t, p_f, p_z = run_pantors(case)
    figs = [p_fig]
    if not args.skip_exudyn:
        import exudyn

        print(f"exudyn {exudyn.__version__}")
        e_fig, e_t, e_f, e_z = run_exudyn(case, p_fig.static_force_at_start)
        figs.append(e_fig)
        n = min(len(p_f), len(e_f))
        if len(p_t) != len(e_t) or not np.allclose(p_t[:n], e_t[:n], atol=1e-9):
            print(
                f"note: output grids differ (pantors {len(p_t)} samples, exudyn {len(e_t)}); "
                f"comparing the first {n}"
            )
        # Statistics on the common grid.
        e_fig.__dict__.update(statistics(e_f[:n]))
        p_fig.__dict__.update(statistics(p_f[:n]))
        rms = float(np.sqrt(np.mean((p_f[:n] - e_f[:n]) ** 2)))
        rms_z = float(np.sqrt(np.mean((p_z[:n] - e_z[:n]) ** 2)))
        z_range = float(np.ptp(p_z[:n]))
    print()
    print(
        f"{'':>10} {'wall s':>8} {'cpu s':>8} {'x real':>7} {'Newton/step':>11} "
        f"{'mean N':>8} {'std N':>8} {'max N':>8} {'min N':>8} {'loss %':>7} {'f(0) N':>8}"
    )
    for fg in figs:
        nps = f"{fg.newton_iterations_per_step:.2f}" if fg.newton_iterations_per_step else "-"
        print(
            f"{fg.name:>10} {fg.wall_time:8.2f} {fg.cpu_time:8.2f} {fg.realtime_factor:7.3f} "
            f"{nps:>11} "
            f"{fg.mean:8.2f} {fg.std:8.2f} {fg.max:8.2f} {fg.min:8.2f} "
            f"{100 * fg.loss_ratio:7.2f} {fg.initial_force:8.2f}"
        )
    out: dict[str, Any] = {
        "case": asdict(case),
        "pantors_commit": git_commit(),
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "runs": [asdict(fg) for fg in figs],
    }
    if len(figs) == 2:
        p, e = figs
        diffs = {k: rel(getattr(p, k), getattr(e, k)) for k in ("mean", "std", "max", "min")}
        diffs["loss_ratio_abs"] = e.loss_ratio - p.loss_ratio
        print()
        print(
            f"exudyn model building + static solve (not in its wall time): {e.setup_time:.2f} s; "
            "pantors' wall time includes its build and its static solves"
        )
        print(
            f"time ratio exudyn/pantors: wall {e.wall_time / p.wall_time:.2f}, "
            f"cpu {e.cpu_time / p.cpu_time:.2f}"
        )
        parts = []
        for k in ("mean", "std", "max", "min"):
            v = diffs[k]
            if math.isnan(v):
                parts.append(f"{k} {getattr(e, k) - getattr(p, k):+.2f} N")
            else:
                parts.append(f"{k} {100 * v:+.2f}%")
        print(
            "relative difference (exudyn - pantors)/pantors: "
            + ", ".join(parts)
            + f"; loss ratio {100 * diffs['loss_ratio_abs']:+.2f} points; "
            f"rms of the force difference {rms:.2f} N"
        )
        print(
            f"wire height at the contact point: rms difference {1e3 * rms_z:.3f} mm "
            f"(pantors range {1e3 * z_range:.2f} mm)"
        )
        out["time_ratio"] = e.wall_time / p.wall_time
        out["cpu_time_ratio"] = e.cpu_time / p.cpu_time
        out["relative_differences"] = {k: (None if math.isnan(v) else v) for k, v in diffs.items()}
        out["force_difference_rms"] = rms
        out["wire_height_difference_rms"] = rms_z
    if args.json:
        args.json.write_text(json.dumps(out, indent=2, allow_nan=False))
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
