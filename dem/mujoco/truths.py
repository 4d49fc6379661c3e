"""Single-staple truths of the MuJoCo engine against closed forms (and a small pile's overlaps).

* :func:`creep` — a staple lying on an incline below its friction angle must stay put;
* :func:`slide` — above it, it slides with a = g (sin theta - mu cos theta);
* :func:`takeoff` — on a plate z = A sin(omega t) it stays in contact for Gamma < 1 and leaves
  it at the phase where sin(phi) = 1 / Gamma otherwise;
* :func:`restitution` — the coefficient of restitution of a flat drop, against the spec's (each drop by
  :func:`staple_drop`, which drops a staple in any orientation, as ``dem.liggghts.drop`` does in LIGGGHTS);
* :func:`pile_overlaps` — the largest overlaps, over the capsule radius, of a settled pile.

An incline is the plate with gravity tilted by theta about the y axis.  The u (l/w = 0.4) of the
experiment, SI units.  ``python -m dem.mujoco.truths --json`` prints every figure.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, replace

import numpy as np

from ..errors import DemError
from ..liggghts.specs import G, ColumnSpec, column_spec
from .model import (EngineSettings, PlateDrive, Poses, StapleModel, build_model, contact_dampratio,
                    scheme_restitution, step)

#: The staples' friction coefficient and restitution in the truths (restitution: the largest
#: that the default EngineSettings honour is 0.34, docs/dem-engines.md).
MU = 0.4
RESTITUTION = 0.25


def truth_spec(mu: float = MU, restitution: float = RESTITUTION, lw: float = 0.4) -> ColumnSpec:
    """The experiment's u with friction ``mu`` on every pair and the given restitution."""
    return column_spec(lw, friction=mu, wall_friction=mu, tube_friction=mu, restitution=restitution)


def _flat_staple(spec: ColumnSpec, settings: EngineSettings, gravity=(0.0, 0.0, -G), height: float = 0.0):
    """One staple lying flat (its plane horizontal) ``height`` above the plate; (model, data)."""
    return _staple(spec, settings, (1.0, 0.0, 0.0, 0.0), gravity, height)


def _staple(spec: ColumnSpec, settings: EngineSettings, quat, gravity=(0.0, 0.0, -G), height: float = 0.0):
    """One staple turned by the unit quaternion ``quat`` (w, x, y, z) with its lowest point ``height``
    above the plate; (model, data)."""
    import mujoco

    from ..liggghts.drop import rotation_matrix

    ends = np.array([p for segment in spec.shape.segments for p in segment]) @ rotation_matrix(quat).T
    z = spec.D / 2 + height - float(ends[:, 2].min())  # a capsule's lowest point is at one of its ends
    sm = build_model(spec, Poses([[0.0, 0.0, z]], [list(quat)]), settings, gravity=gravity)
    return sm, mujoco.MjData(sm.model)


def _tilted(theta_deg: float):
    th = math.radians(theta_deg)
    return (G * math.sin(th), 0.0, -G * math.cos(th))


# ------------------------------------------------------------------ records
@dataclass(frozen=True)
class CreepTruth:
    """Mean speed down the slope (um/s) over ``window`` s after ``settle`` s at rest."""

    theta_deg: float
    mu: float
    noslip_iterations: int
    dampratio: float
    speed_um_s: float
    settle: float
    window: float
    limit_um_s: float = 0.1

    @property
    def passed(self) -> bool:
        return bool(abs(self.speed_um_s) < self.limit_um_s)


@dataclass(frozen=True)
class SlideTruth:
    """Acceleration down the slope (m/s^2) fitted over ``window`` s, against g (sin - mu cos)."""

    theta_deg: float
    mu: float
    acceleration: float
    expected: float
    window: float

    @property
    def relative_error(self) -> float:
        return self.acceleration / self.expected - 1.0

    @property
    def passed(self) -> bool:
        return bool(abs(self.relative_error) < 0.02)


@dataclass(frozen=True)
class TakeoffTruth:
    """Contact with a plate z = A sin(2 pi f t) over ``periods`` periods.

    ``always_in_contact``: the staple pushed on the plate at every step; ``phase``: the plate's
    phase (rad) of the first take-off, fitted to the position record (:func:`takeoff`);
    ``expected`` asin(1 / Gamma) (nan for Gamma <= 1).
    """

    gamma: float
    f: float
    steps_per_period: int
    periods: int
    always_in_contact: bool
    phase: float
    expected: float

    @property
    def error(self) -> float:
        return self.phase - self.expected

    @property
    def passed(self) -> bool:
        if self.gamma <= 1.0:
            return self.always_in_contact
        return bool((not self.always_in_contact) and abs(self.error) < 0.02)


@dataclass(frozen=True)
class RestitutionTruth:
    """Flat drops onto the plate: e = -v_after / v_before (vertical, centre of mass) of each.

    The drops' heights step through one time step's fall (``heights``, m), so that the contact
    starts at evenly spread points within a step: where the contact lasts only a few steps, e
    depends on that point, and the spread (``e_min``, ``e_max``) says how much.  ``e_scheme``:
    the same average predicted by :func:`scheme_restitution` (MuJoCo's soft-contact law under
    its semi-implicit Euler step, no simulation).
    """

    spec_restitution: float
    dampratio: float
    timeconst_steps: float
    heights: tuple
    e_each: tuple
    e_scheme: float

    @property
    def e(self) -> float:
        return float(np.mean(self.e_each))

    @property
    def e_min(self) -> float:
        return float(np.min(self.e_each))

    @property
    def e_max(self) -> float:
        return float(np.max(self.e_each))


@dataclass(frozen=True)
class OverlapTruth:
    """Overlaps (capsule penetration depth over r = D/2) of a pile settled for ``settle`` s."""

    n_staples: int
    settle: float
    contacts: int
    max_overlap_over_r: float
    median_overlap_over_r: float
    max_speed: float  # m/s, the fastest staple at the end


# ------------------------------------------------------------------ truths
def creep(theta_deg: float = 15.0, noslip_iterations: int = 3, settle: float = 0.2, window: float = 0.3,
          spec: ColumnSpec | None = None, settings: EngineSettings | None = None) -> CreepTruth:
    """A staple lying on an incline of ``theta_deg``: its mean speed down the slope."""
    spec = spec or truth_spec()
    settings = replace(settings or EngineSettings(), noslip_iterations=noslip_iterations)
    sm, data = _flat_staple(spec, settings, _tilted(theta_deg))
    a = sm.qpos_adr[0]
    step(sm, data, PlateDrive(), int(round(settle / sm.dt)))
    x0, n = float(data.qpos[a]), int(round(window / sm.dt))
    step(sm, data, PlateDrive(), n)
    speed = (float(data.qpos[a]) - x0) / (n * sm.dt)
    return CreepTruth(theta_deg, spec.material.wall_friction, noslip_iterations,
                      contact_dampratio(spec.material.restitution, settings, settings.dt(spec.f)), speed * 1e6, settle, window)


def slide(theta_deg: float = 30.0, start: float = 0.02, window: float = 0.1, spec: ColumnSpec | None = None,
          settings: EngineSettings | None = None) -> SlideTruth:
    """A staple released on an incline steeper than its friction angle: its fitted acceleration."""
    spec = spec or truth_spec()
    settings = settings or EngineSettings()
    sm, data = _flat_staple(spec, settings, _tilted(theta_deg))
    a = sm.qpos_adr[0]
    step(sm, data, PlateDrive(), int(round(start / sm.dt)))
    t, x = [], []
    for _ in range(int(round(window / sm.dt))):
        step(sm, data, PlateDrive())
        t.append(float(data.time))
        x.append(float(data.qpos[a]))
    acc = 2.0 * np.polyfit(np.array(t) - t[0], np.array(x), 2)[0]
    th, mu = math.radians(theta_deg), spec.material.wall_friction
    return SlideTruth(theta_deg, mu, float(acc), G * (math.sin(th) - mu * math.cos(th)), window)


def _plate_force(sm: StapleModel, data) -> tuple[float, int]:
    """Total normal force (N) of the staple-plate contacts and their number."""
    import mujoco

    total, n = 0.0, 0
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if sm.plate_geom in (c.geom1, c.geom2):
            mujoco.mj_contactForce(sm.model, data, i, f6)
            total += f6[0]
            n += 1
    return total, n


def takeoff(gamma: float, f: float = 30.0, periods: int = 3, spec: ColumnSpec | None = None,
            settings: EngineSettings | None = None) -> TakeoffTruth:
    """A staple lying on a plate that moves as z = A sin(2 pi f t) from t = 0, the staple moving
    with it: does it keep touching, and at which phase does it leave the plate?

    The take-off time t0 is fitted to the position record of the first flight: the gap between
    the staple's underside and the plate against that of a free flight launched from the plate
    at t0 (the plate's known motion, ballistic staple), over the flight's first 0.1 period.
    """
    import mujoco
    from scipy.optimize import minimize_scalar

    spec = replace(spec or truth_spec(), f=f)
    settings = settings or EngineSettings()
    sm, data = _flat_staple(spec, settings)
    drive = PlateDrive.at_gamma(gamma, f)
    mujoco.mj_forward(sm.model, data)
    data.qvel[sm.qvel_adr[0] + 2] = drive.state(0.0)[1]
    z_adr, r = sm.qpos_adr[0] + 2, spec.D / 2
    times, gaps, touching = [], [], []
    for _ in range(periods * settings.steps_per_period):
        step(sm, data, drive)
        force, n = _plate_force(sm, data)
        times.append(float(data.time))
        gaps.append(float(data.qpos[z_adr]) - r - float(data.qpos[sm.plate_qpos]))
        touching.append(n > 0 and force > 0.0)
    times, gaps, touching = np.array(times), np.array(gaps), np.array(touching)
    always = bool(np.all(touching))
    phase = math.nan
    if not always:
        k = int(np.argmax(~touching))  # the first step that ends without a pushing contact
        period = 1.0 / f
        back = np.flatnonzero(touching[k:])
        end = k + (int(back[0]) if len(back) else len(touching) - k)
        sel = slice(k, max(k + 2, min(end, k + int(0.1 * settings.steps_per_period))))
        t, gap = times[sel], gaps[sel]

        def flight_gap(t0):
            z0, v0, _ = drive.state(t0)
            return z0 + v0 * (t - t0) - 0.5 * G * (t - t0) ** 2 - np.array([drive.state(x)[0] for x in t])

        fit = minimize_scalar(lambda t0: float(np.sum((flight_gap(t0) - gap) ** 2)),
                              bounds=(times[k] - 0.1 * period, times[k]), method="bounded",
                              options={"xatol": 1e-9 * period})
        phase = (2 * math.pi * f * fit.x) % (2 * math.pi)
    expected = math.asin(1.0 / gamma) if gamma > 1.0 else math.nan
    return TakeoffTruth(gamma, f, settings.steps_per_period, periods, always, float(phase), expected)


@dataclass(frozen=True)
class StapleDrop:
    """One drop: the vertical speed (m/s) of the centre of mass just before the first contact
    (``v_before``, < 0) and just after it (``v_after``), e = -v_after / v_before, and the kinetic
    energy (translational + rotational) after over before; e = ke_ratio = 0 and ``left_plate``
    False when the staple never left the plate within the drop's time."""

    v_before: float
    v_after: float
    e: float
    ke_ratio: float
    left_plate: bool


def staple_drop(spec: ColumnSpec, settings: EngineSettings, height: float, quat=(1.0, 0.0, 0.0, 0.0),
                seconds: float = 0.2) -> StapleDrop:
    """A staple released at rest in orientation ``quat`` with its lowest point ``height`` m above the
    plate, for at most ``seconds``: its vertical speeds just before the first contact and just
    after the last of that contact (the first step that ends without a contact)."""
    sm, data = _staple(spec, settings, quat, height=height)
    a = sm.qvel_adr[0]
    mass, inertia = sm.mass.mass, np.asarray(sm.mass.inertia)

    def kinetic():  # a free joint's angular velocity is in the body frame, as its inertia
        v, w = data.qvel[a:a + 3], data.qvel[a + 3:a + 6]
        return 0.5 * mass * float(v @ v) + 0.5 * float(w @ inertia @ w)

    before, ke_before = math.nan, math.nan
    for _ in range(int(round(seconds / sm.dt))):
        v, ke = float(data.qvel[a + 2]), kinetic()
        step(sm, data, PlateDrive())
        if data.ncon and math.isnan(before):
            before, ke_before = v, ke
        elif not math.isnan(before) and not data.ncon:
            after = float(data.qvel[a + 2])
            return StapleDrop(before, after, -after / before, kinetic() / ke_before, True)
    return StapleDrop(before, math.nan, 0.0, 0.0, False)  # never left the plate


def _drop(spec: ColumnSpec, settings: EngineSettings, height: float) -> float:
    """e of one flat drop from ``height`` m (:func:`staple_drop`)."""
    return staple_drop(spec, settings, height).e


def drop_heights(height: float, phases: int, dt: float) -> tuple:
    """``phases`` release heights (m) spread evenly over one time step's fall above ``height`` (the
    fall's speed at ``height`` times dt), so that the contact starts at evenly spread points of a step."""
    v_in = math.sqrt(2 * G * height)
    return tuple(float(height + (k + 0.5) / phases * v_in * dt) for k in range(phases))


def restitution(height: float = 0.005, phases: int = 9, spec: ColumnSpec | None = None,
                settings: EngineSettings | None = None) -> RestitutionTruth:
    """A staple dropped flat onto the plate from ``phases`` heights spread over one step's fall
    above ``height`` (m)."""
    spec = spec or truth_spec()
    settings = settings or EngineSettings()
    dt, v_in = settings.dt(spec.f), math.sqrt(2 * G * height)
    entries = (np.arange(phases) + 0.5) / phases
    heights = drop_heights(height, phases, dt)
    zeta = contact_dampratio(spec.material.restitution, settings, settings.dt(spec.f))
    predicted = [scheme_restitution(zeta, settings.timeconst_steps, settings.impedance, dt, v_in, x) for x in entries]
    return RestitutionTruth(spec.material.restitution, zeta, settings.timeconst_steps, heights,
                            tuple(_drop(spec, settings, h) for h in heights), float(np.mean(predicted)))


def pile_overlaps(n: int = 20, settle: float = 0.6, seed: int = 1, spec: ColumnSpec | None = None,
                  settings: EngineSettings | None = None) -> OverlapTruth:
    """``n`` staples dropped into the tube from a loose random stack and left ``settle`` s."""
    import mujoco

    from .pour import loose_stack

    spec = spec or truth_spec()
    settings = settings or EngineSettings()
    R = spec.tube_diameter / 2
    poses = loose_stack(spec.shape, n, R, seed)
    sm = build_model(spec, poses, settings, tube_height=float(poses.positions[:, 2].max()) + spec.w)
    data = mujoco.MjData(sm.model)
    step(sm, data, PlateDrive(), int(round(settle / sm.dt)))
    depth = np.array([-data.contact[i].dist for i in range(data.ncon)])
    depth = np.clip(depth, 0.0, None) / (spec.D / 2)
    speeds = np.array([np.linalg.norm(data.qvel[a:a + 3]) for a in sm.qvel_adr])
    return OverlapTruth(n, settle, int(data.ncon), float(depth.max(initial=0.0)),
                        float(np.median(depth)) if len(depth) else 0.0, float(speeds.max()))


def all_truths() -> dict:
    """Every truth at the engine's default settings (and the creep at the spec's default restitution)."""
    out = {
        "settings": asdict(EngineSettings()),
        "creep_noslip0": creep(noslip_iterations=0),
        "creep_noslip3": creep(noslip_iterations=3),
        "slide": slide(),
        "takeoff_0.8": takeoff(0.8),
        "takeoff_1.5": takeoff(1.5),
        "takeoff_2": takeoff(2.0),
        "restitution": restitution(),
        "pile": pile_overlaps(),
    }
    # the spec's default restitution, 0.5, is refused at the defaults: what it would do at 5 steps
    soft = EngineSettings(timeconst_steps=5.0, min_dampratio=0.0)
    out["restitution_e0.5_tc5"] = restitution(spec=truth_spec(restitution=0.5), settings=soft)
    out["creep_e0.5_tc5"] = creep(spec=truth_spec(restitution=0.5), settings=soft)
    return out


def _plain(value):
    """A record (or a settings dict) as JSON-ready values: its derived figures added, nan as None."""
    if hasattr(value, "__dataclass_fields__"):
        d = asdict(value)
        for name in ("passed", "relative_error", "error", "e", "e_min", "e_max"):
            if hasattr(type(value), name):
                d[name] = getattr(value, name)
        value = d
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in value.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dem.mujoco.truths", description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)
    try:
        figures = {k: _plain(v) for k, v in all_truths().items()}
    except DemError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(figures, indent=2, default=float, allow_nan=False))
    else:
        for k, v in figures.items():
            print(k, v)
    return 0


if __name__ == "__main__":
    sys.exit(main())
