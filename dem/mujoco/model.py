"""MJCF model of N rigid staples (exact capsules) on a plate, optionally in a tube, for MuJoCo.

Each staple is one free body carrying one capsule of diameter D per centre-line segment of the
toolkit's shape (:mod:`dem.geometry`); its mass and inertia are those of the exact swept volume
(:func:`dem.mujoco.inertia.mass_properties`), set on the body, never summed by MuJoCo from
overlapping capsules.  Contacts: elliptic friction cones (true static friction, with the
``noslip`` pass), PGS, a solref time constant of a few time steps.  The plate is a heavy body on a
slide joint whose position and velocity :class:`PlateDrive` prescribes every step, so that the
contacts see its velocity.

SI units (m, s, kg).  :func:`build_model` takes a :class:`~dem.liggghts.specs.ColumnSpec`
and the staples' poses, so that a run driver can build a column from a preparation's poses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..errors import InputError
from ..liggghts.specs import G, ColumnSpec, Material
from .inertia import MassProperties, mass_properties

# ------------------------------------------------------------------ the spec's parameters
#: How the engine treats every parameter of ColumnSpec (and Material): ``model`` — used by
#: :func:`build_model`; ``protocol`` — the run's schedule and preparation, for the run driver (the
#: model does not depend on them); ``default only`` — parameters of LIGGGHTS's soft-sphere contact
#: law or its sphere chains, which rigid capsules do not have: the default value is read as "the
#: engine's own contact law" and any other value is refused (:func:`check_spec`).
PARAM_STATUS: dict[str, tuple[str, str]] = {
    "lw": ("model", "the staple's centre line (dem.geometry)"),
    "shape_spec": ("model", "the particle's family (dem.geometry); any planar polyline"),
    "w": ("model", "backbone length"),
    "d_over_w": ("model", "capsule diameter D = d_over_w w"),
    "density": ("model", "mass = density x exact swept volume"),
    "friction": ("model", "Coulomb coefficient of staple-staple contacts (elliptic cone)"),
    "wall_friction": ("model", "Coulomb coefficient of staple-plate contacts"),
    "tube_friction": ("model", "Coulomb coefficient of staple-tube contacts"),
    "restitution": ("model", "the solref damping ratio whose discrete contact restitutes e on average "
                             "(contact_dampratio); refused when it falls below EngineSettings.min_dampratio"),
    "tube_diameter": ("model", "inner diameter of the tube (walls of boxes)"),
    "plate_half_width": ("model", "half width of the plate"),
    "f": ("model", "plate frequency (PlateDrive) and the time step, dt = 1 / (f steps_per_period)"),
    "seed": ("protocol", "seed of the preparation's poses"),
    "preset": ("protocol", "base parameter set"),
    "column_height": ("protocol", "target height of the preparation"),
    "phi_guess": ("protocol", "packing fraction that sizes the pour"),
    "gamma_prep": ("protocol", "Gamma of the in-tube shaking (PlateDrive)"),
    "t_prep": ("protocol", "duration of the in-tube shaking"),
    "t_collapse": ("protocol", "duration of a collapse"),
    "t_settle": ("protocol", "settling after the pour"),
    "t_rest": ("protocol", "rest after shaking"),
    "ramp_periods": ("protocol", "amplitude ramp (PlateDrive.ramp_time)"),
    "stop_fraction": ("protocol", "early stop of a collapse"),
    "chunk_periods": ("protocol", "how often a collapse checks its stop rule"),
    "phi_prep": ("protocol", "number of staples poured"),
    "height_tolerance": ("protocol", "top-ups of the preparation"),
    "t_topup": ("protocol", "shaking after a top-up"),
    "max_topups": ("protocol", "number of top-ups"),
    "prep_dump_periods": ("protocol", "frames of the preparation"),
    "spacing": ("default only", "sphere spacing of a clump: the capsules are exact"),
    "section_thickness": ("default only", "the capsule's diameter is D"),
    "section_width": ("default only", "a flat rod (parallel sphere chains) has no capsule form"),
    "youngs": ("default only", "no contact modulus: contacts are rigid, softened by solref over a few steps"),
    "poisson": ("default only", "no contact modulus"),
    "dt_fraction": ("default only", "the time step is EngineSettings.steps_per_period, not a Rayleigh time"),
    "rolling_friction": ("default only", "no rolling resistance (condim 3)"),
    "tangential": ("default only", "no tangential spring: a sticking contact is rigid"),
    "normal": ("default only", "the normal law is MuJoCo's soft constraint (solref, solimp)"),
    "hooke_velocity": ("default only", "no Hooke spring"),
    "kt_over_kn": ("default only", "no tangential spring"),
}


#: The parameters of the sphere chain, which the ``spheres`` geometry honours (its staples are LIGGGHTS's
#: clumps of spheres, :func:`dem.liggghts.clump.clump_spheres`).
SPHERE_CHAIN_PARAMS = ("spacing", "section_thickness")
#: The staple's geometry: exact capsules along the centre line, or the sphere chain of LIGGGHTS's clump.
GEOMETRIES = ("capsules", "spheres")


def check_spec(spec: ColumnSpec, settings: EngineSettings | None = None) -> None:
    """Refuse (one-line InputError) a spec with a parameter this engine cannot honour (with the
    ``spheres`` geometry of ``settings``, the sphere chain's parameters are honoured)."""
    default_spec, default_material = ColumnSpec(lw=spec.lw), Material()
    honoured = SPHERE_CHAIN_PARAMS if settings is not None and settings.geometry == "spheres" else ()
    for name, (status, why) in PARAM_STATUS.items():
        if status != "default only" or name in honoured:
            continue
        on_material = hasattr(default_material, name)
        value = getattr(spec.material if on_material else spec, name)
        default = getattr(default_material if on_material else default_spec, name)
        if value != default:
            raise InputError(f"{name} = {value!r} cannot be honoured by the MuJoCo engine ({why}); "
                             f"only its default {default!r} is allowed")


# ------------------------------------------------------------------ the engine's own settings
@dataclass(frozen=True)
class EngineSettings:
    """MuJoCo's settings (docs/dem-engines.md gives the measured consequences).

    ``steps_per_period``: time steps per plate period (dt = 1 / (f n)); ``timeconst_steps``: the
    solref time constant in time steps (MuJoCo's floor is 2); ``impratio``: ratio of frictional
    to normal impedance (larger: less creep in stick); ``noslip_iterations``: the post-pass that
    removes the soft model's creep; ``iterations``/``tolerance``: PGS; ``impedance``: solimp's
    d (constant over the penetration); ``geometry``: the staple's shape, ``capsules`` (exact, one per
    centre-line segment) or ``spheres`` (the sphere chain of LIGGGHTS's clump, with the exact
    capsules' mass and inertia: the contact law alone set against LIGGGHTS's, on the same
    geometry); ``min_dampratio``: the smallest solref damping ratio the
    spec's restitution may map to — below it a resting contact micro-bounces (a limit cycle of
    speed ~ g dt) and staples walk down slopes that they should stick on (docs/dem-engines.md:
    at 2 time steps, ratio 0.55 creeps at 140 um/s on 15 degrees, 0.6 at 4e-5 um/s).
    """

    steps_per_period: int = 334
    timeconst_steps: float = 2.0
    impratio: float = 10.0
    noslip_iterations: int = 3
    iterations: int = 100
    tolerance: float = 1e-10
    impedance: float = 0.99
    min_dampratio: float = 0.6
    geometry: str = "capsules"

    def validate(self) -> None:
        def bad(name, allowed):
            raise InputError(f"{name} must be {allowed}, got {getattr(self, name)!r}")

        for name, lo, hi in (("steps_per_period", 10, 10**7), ("noslip_iterations", 0, 1000),
                             ("iterations", 1, 10000)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
                bad(name, f"an integer in [{lo}, {hi}]")
        for name, lo, hi in (("timeconst_steps", 2.0, 100.0), ("impratio", 1.0, 1e4), ("tolerance", 0.0, 1e-2),
                             ("min_dampratio", 0.0, 2.0)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
                bad(name, f"in [{lo:g}, {hi:g}]")
        if not (isinstance(self.impedance, (int, float)) and 0.5 <= self.impedance < 1.0):
            bad("impedance", "in [0.5, 1)")
        if self.geometry not in GEOMETRIES:
            bad("geometry", f"one of {', '.join(GEOMETRIES)}")

    def dt(self, f: float) -> float:
        """Time step (s) at plate frequency ``f`` (Hz)."""
        return 1.0 / (f * self.steps_per_period)


#: Impact speed (m/s, a 5 mm drop) at which :func:`contact_dampratio` matches the restitution.
REFERENCE_IMPACT_SPEED = 0.3
#: Contact entry points (fractions of a step) over which the scheme's restitution is averaged.
ENTRY_POINTS = 64


def scheme_restitution(zeta: float, timeconst_steps: float, impedance: float, dt: float, v_in: float,
                       entry: float) -> float:
    """Restitution of MuJoCo's soft contact as its time stepping gives it, by arithmetic alone.

    The normal constraint obeys ``a1 + d (b v + k r) = (1 - d) a0`` (MuJoCo's soft-constraint
    law; positive solref: ``b = 2 / (d tc)``, ``k = d / (d^2 tc^2 zeta^2)``, d constant here),
    the force may only push (``a1 >= a0``), and semi-implicit Euler advances ``v += dt a1``,
    ``r += dt v``.  The contact starts with penetration ``entry v_in dt`` (entry in (0, 1)) and
    speed ``v_in`` (m/s); it ends when r > 0 again.  a0 = -g.
    """
    tc, d = timeconst_steps * dt, impedance
    damping, stiffness = 2.0 / tc, 1.0 / (tc * tc * zeta * zeta)  # d b and d k
    r, v = -entry * v_in * dt, -v_in
    for _ in range(int(20 * timeconst_steps * (1.0 + zeta)) + 100):  # far longer than any bounce
        a = max(-(1 - d) * G - damping * v - stiffness * r, -G)
        v += dt * a
        r += dt * v
        if r > 0:
            return (v - dt * G) / v_in  # and the free step after it, as a drop measures it
    return 0.0  # still in contact: no bounce


def mean_scheme_restitution(zeta: float, timeconst_steps: float, impedance: float, dt: float,
                            v_in: float = REFERENCE_IMPACT_SPEED) -> float:
    """:func:`scheme_restitution` averaged over evenly spread entry points within a step."""
    entries = (np.arange(ENTRY_POINTS) + 0.5) / ENTRY_POINTS
    return float(np.mean([scheme_restitution(zeta, timeconst_steps, impedance, dt, v_in, x) for x in entries]))


@lru_cache(maxsize=256)
def _dampratio(restitution: float, timeconst_steps: float, impedance: float, dt: float, floor: float) -> float:
    from scipy.optimize import brentq

    lo = max(floor, 0.05)
    e_max = mean_scheme_restitution(lo, timeconst_steps, impedance, dt)
    if restitution > e_max:
        raise InputError(f"restitution = {restitution:g} cannot be honoured by the MuJoCo engine with static friction "
                         f"at timeconst_steps = {timeconst_steps:g}: it needs a solref damping ratio below "
                         f"min_dampratio = {floor:g} (resting staples would micro-bounce and creep); "
                         f"allowed: restitution <= {e_max:.3g}")
    return float(brentq(lambda z: mean_scheme_restitution(z, timeconst_steps, impedance, dt) - restitution,
                        lo, 100.0, xtol=1e-6))


def contact_dampratio(restitution: float, settings: EngineSettings, dt: float) -> float:
    """The solref damping ratio whose contacts restitute ``restitution`` on average at the
    reference impact speed (:func:`mean_scheme_restitution`: the discrete scheme's, not the
    continuous oscillator's, which differs by far at a time constant of 2 steps), or a one-line
    InputError when that ratio falls below ``settings.min_dampratio`` (the spec's restitution is
    then refused, never clamped)."""
    if not 0.0 < restitution <= 1.0:
        raise InputError(f"restitution must be in (0, 1], got {restitution!r}")
    return _dampratio(float(restitution), float(settings.timeconst_steps), float(settings.impedance), float(dt),
                      float(settings.min_dampratio))


# ------------------------------------------------------------------ poses and the model
@dataclass(frozen=True)
class Poses:
    """Staples' centres of mass (N, 3), m, and orientations as unit quaternions (N, 4), (w, x, y, z)
    rotating the body frame of :mod:`dem.geometry` into the world."""

    positions: np.ndarray
    quaternions: np.ndarray

    def __post_init__(self):
        p = np.asarray(self.positions, float).reshape(-1, 3)
        q = np.asarray(self.quaternions, float).reshape(-1, 4)
        if len(p) != len(q):
            raise InputError(f"poses: {len(p)} positions but {len(q)} quaternions")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            raise InputError("poses must be finite numbers")
        norm = np.linalg.norm(q, axis=1)
        if np.any(np.abs(norm - 1.0) > 1e-6):
            raise InputError(f"quaternions must have unit norm, got {norm[np.argmax(np.abs(norm - 1))]:.6g}")
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "quaternions", q / norm[:, None])

    def __len__(self) -> int:
        return len(self.positions)


#: Plate thickness (m) and its mass as a multiple of one staple's: heavy enough that contact
#: impulses within a step do not move it (its position and velocity are reset every step).
PLATE_THICKNESS = 0.002
PLATE_MASS_RATIO = 1.0e6
#: Number of flat walls that make the tube.
TUBE_WALLS = 32


@dataclass(frozen=True)
class StapleModel:
    """A compiled model and what a driver needs to run it.

    ``qpos_adr[i]``/``qvel_adr[i]``: the address of staple i's free joint (position 3 + quaternion
    4; velocity 3 + angular 3); ``plate_qpos``/``plate_qvel``: the plate's slide joint; ``dt`` s.
    """

    model: object  # mujoco.MjModel
    mjcf: str
    spec: ColumnSpec
    settings: EngineSettings
    mass: MassProperties
    n_staples: int
    dt: float
    plate_mass: float
    qpos_adr: np.ndarray
    qvel_adr: np.ndarray
    plate_qpos: int
    plate_qvel: int
    staple_geoms: np.ndarray = field(repr=False)  # (N, k) geom ids
    plate_geom: int = -1

    def staple_of_geom(self) -> np.ndarray:
        """Staple index of every geom (-1: plate or tube)."""
        out = np.full(self.model.ngeom, -1, dtype=int)
        for i, ids in enumerate(self.staple_geoms):
            out[ids] = i
        return out


def _f(x) -> str:
    return " ".join(f"{float(v):.12g}" for v in np.atleast_1d(x))


def build_mjcf(spec: ColumnSpec, poses: Poses, settings: EngineSettings, tube_height: float = 0.0,
               gravity=(0.0, 0.0, -G)) -> tuple[str, MassProperties, float]:
    """The MJCF text of the column, the staple's mass properties and the plate's mass (kg).

    ``tube_height`` > 0 adds the tube (walls from the plate's top to that height, m).
    """
    settings.validate()
    check_spec(spec, settings)
    shape = spec.shape
    mp = mass_properties(shape, spec.material.density)
    dt = settings.dt(spec.f)
    m = spec.material
    zeta = contact_dampratio(m.restitution, settings, dt)
    tc = settings.timeconst_steps * dt
    d = settings.impedance
    solref = f"{tc:.12g} {zeta:.12g}"
    solimp = f"{d:.12g} {d:.12g} {shape.D / 2:.12g} 0.5 2"
    r = shape.D / 2
    I = mp.inertia
    inertial = (f'<inertial pos="0 0 0" mass="{mp.mass:.12g}" fullinertia="{I[0, 0]:.12g} {I[1, 1]:.12g} '
                f'{I[2, 2]:.12g} {I[0, 1]:.12g} {I[0, 2]:.12g} {I[1, 2]:.12g}"/>')
    if settings.geometry == "spheres":
        from ..liggghts.clump import clump_spheres

        capsules = "".join(f'<geom type="sphere" size="{c[3]:.12g}" pos="{_f(c[:3])}"/>' for c in clump_spheres(spec))
    else:
        capsules = "".join(f'<geom type="capsule" size="{r:.12g}" fromto="{_f(a)} {_f(b)}"/>' for a, b in shape.segments)
    plate_mass = PLATE_MASS_RATIO * mp.mass
    hw = spec.plate_half_width
    lines = [
        '<mujoco model="staples">',
        '<compiler inertiafromgeom="false" angle="radian"/>',
        f'<option timestep="{dt:.12g}" gravity="{_f(gravity)}" cone="elliptic" impratio="{settings.impratio:.12g}" '
        f'noslip_iterations="{settings.noslip_iterations}" solver="PGS" iterations="{settings.iterations}" '
        f'tolerance="{settings.tolerance:.12g}" integrator="Euler"/>',
        '<size memory="512M"/>',
        "<default>",
        # staples: contype 1 / conaffinity 1 + 4; plate: contype 2 / conaffinity 1; tube: contype 4 /
        # conaffinity 0 (plate and tube touch staples only; a staple whose conaffinity loses the 4 no
        # longer touches the tube: exempt_from_tube)
        f'<geom condim="3" contype="1" conaffinity="5" margin="0" solref="{solref}" solimp="{solimp}" '
        f'friction="{m.friction:.12g} 0 0"/>',
        "</default>",
        "<worldbody>",
        f'<body name="plate" pos="0 0 0"><joint name="plate" type="slide" axis="0 0 1"/>'
        f'<inertial pos="0 0 0" mass="{plate_mass:.12g}" diaginertia="1 1 1"/>'
        f'<geom name="plate" type="box" size="{hw:.12g} {hw:.12g} {PLATE_THICKNESS / 2:.12g}" '
        f'pos="0 0 {-PLATE_THICKNESS / 2:.12g}" contype="2" conaffinity="1" priority="1" friction="{m.wall_friction:.12g} 0 0"/>'
        "</body>",
    ]
    if tube_height > 0:
        R = spec.tube_diameter / 2
        t = shape.D
        half_len = (R + t) * math.tan(math.pi / TUBE_WALLS) * 1.05
        for k in range(TUBE_WALLS):
            a = 2 * math.pi * k / TUBE_WALLS
            c = R + t / 2
            lines.append(
                f'<geom name="tube{k}" type="box" size="{t / 2:.12g} {half_len:.12g} {tube_height / 2:.12g}" '
                f'pos="{c * math.cos(a):.12g} {c * math.sin(a):.12g} {tube_height / 2:.12g}" '
                f'euler="0 0 {a:.12g}" contype="4" conaffinity="0" priority="1" friction="{m.tube_friction:.12g} 0 0"/>')
    for i, (p, q) in enumerate(zip(poses.positions, poses.quaternions)):
        lines.append(f'<body name="s{i}" pos="{_f(p)}" quat="{_f(q)}"><freejoint name="s{i}"/>{inertial}{capsules}</body>')
    lines += ["</worldbody>", "</mujoco>"]
    return "\n".join(lines) + "\n", mp, plate_mass


def build_model(spec: ColumnSpec, poses: Poses, settings: EngineSettings | None = None, tube_height: float = 0.0,
                gravity=(0.0, 0.0, -G)) -> StapleModel:
    """Compile the column (:func:`build_mjcf`) into a :class:`StapleModel`."""
    import mujoco

    settings = settings or EngineSettings()
    mjcf, mp, plate_mass = build_mjcf(spec, poses, settings, tube_height, gravity)
    model = mujoco.MjModel.from_xml_string(mjcf)
    n = len(poses)
    jnt = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"s{i}") for i in range(n)]
    plate_j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "plate")
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"s{i}") for i in range(n)]
    geoms = np.array([np.flatnonzero(model.geom_bodyid == b) for b in bodies]).reshape(n, -1)
    return StapleModel(
        model=model, mjcf=mjcf, spec=spec, settings=settings, mass=mp, n_staples=n, dt=float(model.opt.timestep),
        plate_mass=plate_mass, qpos_adr=np.array(model.jnt_qposadr[jnt], int),
        qvel_adr=np.array(model.jnt_dofadr[jnt], int), plate_qpos=int(model.jnt_qposadr[plate_j]),
        plate_qvel=int(model.jnt_dofadr[plate_j]), staple_geoms=geoms,
        plate_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "plate"))


def exempt_from_tube(sm: StapleModel, staples) -> None:
    """Let the ``staples`` (indices) pass through the tube's walls: their geoms stop colliding with
    the tube (and only with it)."""
    for i in staples:
        sm.model.geom_conaffinity[sm.staple_geoms[i]] = 1


# ------------------------------------------------------------------ the plate's motion
@dataclass(frozen=True)
class PlateDrive:
    """Prescribed plate height z(t) = A(t) sin(omega t), A(t) = A min(1, t / ramp_time) (m, s).

    :meth:`apply` sets the plate's position and velocity at ``data.time`` and the force that
    gives it the prescribed acceleration against gravity, before each ``mj_step``.
    """

    amplitude: float = 0.0
    f: float = 30.0
    ramp_time: float = 0.0

    @classmethod
    def at_gamma(cls, gamma: float, f: float, ramp_time: float = 0.0) -> PlateDrive:
        """Peak acceleration ``gamma`` g at frequency ``f`` (Hz)."""
        return cls(gamma * G / (2 * math.pi * f) ** 2, f, ramp_time)

    def state(self, t: float) -> tuple[float, float, float]:
        """(z, dz/dt, d2z/dt2) at time t."""
        w = 2 * math.pi * self.f
        if self.ramp_time > 0 and t < self.ramp_time:
            A, dA = self.amplitude * t / self.ramp_time, self.amplitude / self.ramp_time
        else:
            A, dA = self.amplitude, 0.0
        s, c = math.sin(w * t), math.cos(w * t)
        return A * s, dA * s + A * w * c, 2 * dA * w * c - A * w * w * s

    def apply(self, sm: StapleModel, data) -> None:
        """Set the plate for the step from ``data.time``: its position z(t), the acceleration
        z''(t) (as an applied force against gravity) and the velocity that makes MuJoCo's
        semi-implicit Euler step land exactly on z(t + dt).  Resetting the position to z(t)
        after a plain Euler step instead would jump it by ~ dt^2 z''/2 per step, far more
        than a resting contact's penetration, and make resting staples chatter."""
        t, dt = float(data.time), sm.dt
        z, _, a = self.state(t)
        z_next = self.state(t + dt)[0]
        data.qpos[sm.plate_qpos] = z
        data.qvel[sm.plate_qvel] = (z_next - z) / dt - dt * a
        data.qfrc_applied[sm.plate_qvel] = sm.plate_mass * (a - float(sm.model.opt.gravity[2]))


def step(sm: StapleModel, data, drive: PlateDrive, n: int = 1) -> None:
    """Advance ``n`` steps with the plate prescribed by ``drive``."""
    import mujoco

    for _ in range(n):
        drive.apply(sm, data)
        mujoco.mj_step(sm.model, data)
