"""Contact-level statistics of clump-clump contacts from ``compute pair/gran/local`` dumps.

A collapse run with a contact record (``contacts/c_<step>.txt``, written by ``dump local``)
holds, per sphere-sphere contact and dump, the columns of :data:`COLUMNS`: the two atom ids,
a periodicity flag, the normal and tangential force (N), the tangential history (the
spring's displacement, m), the overlap delta (m) and the two bodies' multisphere ids.

:class:`ContactStatistics` (a compute object: ``compute()`` returns ``self``; the results are
properties that refuse to be read before) measures

- the share of sphere contacts, and of body-body contacts, at the Coulomb limit: the tangential
  spring force k_t |h| >= (1 - slack) mu |F_n|, with LIGGGHTS's Hertz-Mindlin stiffness
  k_t = 8 G* sqrt(r* delta), G* = E / (4 (2 - nu)(1 + nu)), r* = r / 2 (src/normal_model_hertz.h,
  src/global_properties.cpp).  A sliding contact has its spring rescaled to exactly mu |F_n|
  (src/tangential_model_history.h); the total tangential force adds the damping of the
  contacts that do not slide, so |F_t| / mu |F_n| is not the test;
- handovers: a sphere contact that starts while its two bodies already touch (through another
  sphere pair).  LIGGGHTS keeps the tangential history per sphere pair, so each handover starts
  its spring from zero;
- the overlap delta / r at impacts: the largest overlap of each sphere-contact episode (a run
  of consecutive dumps in which the pair touches), r the sphere radius.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from dem.errors import DemError

COLUMNS = ("id1", "id2", "periodic", "fnx", "fny", "fnz", "ftx", "fty", "ftz", "hx", "hy", "hz", "delta",
           "body1", "body2")


class ContactDumpError(DemError):
    """A contact dump is missing, truncated or has the wrong columns."""


def read_contact_dump(path) -> tuple[int, np.ndarray]:
    """``(step, rows)`` of one ``dump local`` file: rows (n, 15) in the order of :data:`COLUMNS`."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ContactDumpError(f"{path}: unreadable contact dump ({exc})") from None
    try:
        step = int(lines[1])
        n = int(lines[3])
    except (IndexError, ValueError):
        raise ContactDumpError(f"{path}: not a LIGGGHTS dump local file") from None
    body = lines[9:9 + n]
    if len(body) != n:
        raise ContactDumpError(f"{path}: truncated ({len(body)} of {n} entries)")
    if n == 0:
        return step, np.zeros((0, len(COLUMNS)))
    rows = np.array([ln.split() for ln in body], dtype=float)
    if rows.shape[1] != len(COLUMNS):
        raise ContactDumpError(f"{path}: {rows.shape[1]} columns, expected {len(COLUMNS)} ({', '.join(COLUMNS)})")
    return step, rows


def contact_files(run_dir) -> list[Path]:
    """The contact dumps of a run, in step order."""
    files = list((Path(run_dir) / "contacts").glob("c_*.txt"))
    return sorted(files, key=lambda p: int(re.findall(r"\d+", p.stem)[-1]))


def _pair_keys(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    lo, hi = np.minimum(a, b).astype(np.int64), np.maximum(a, b).astype(np.int64)
    return lo * (1 << 31) + hi


class ContactStatistics:
    """Contact statistics of a sequence of contact dumps.

    ``friction``: the particle-particle friction coefficient mu; ``radius``: the sphere
    radius r (m); ``youngs`` (Pa) and ``poisson``: the spheres' material; ``every``: steps
    between consecutive dumps of one window (dumps further apart start a new window: no
    handover is counted across the gap); ``dt``: the time step (s); ``slack``: a contact is at
    the Coulomb limit when k_t |h| >= (1 - slack) mu |F_n|.
    """

    def __init__(self, friction: float, radius: float, youngs: float, poisson: float, every: int, dt: float,
                 slack: float = 0.02):
        if not (friction > 0 and radius > 0 and youngs > 0 and -1 < poisson < 0.5 and every >= 1 and dt > 0
                and 0 <= slack < 1):
            raise ValueError("friction, radius, youngs, dt must be > 0, poisson in (-1, 0.5), every >= 1 "
                             "and slack in [0, 1)")
        self.friction, self.radius, self.every, self.dt, self.slack = friction, radius, int(every), dt, slack
        self.g_eff = youngs / (4 * (2 - poisson) * (1 + poisson))
        self._done = False

    def spring_ratio(self, rows: np.ndarray) -> np.ndarray:
        """k_t |h| / (mu |F_n|) of each contact row (inf where F_n = 0)."""
        kt = 8 * self.g_eff * np.sqrt(0.5 * self.radius * rows[:, 12])
        spring = kt * np.linalg.norm(rows[:, 9:12], axis=1)
        fn = np.linalg.norm(rows[:, 3:6], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(fn > 0, spring / (self.friction * fn), np.inf)

    def compute(self, dumps) -> "ContactStatistics":
        """``dumps``: an iterable of ``(step, rows)`` (see :func:`read_contact_dump`) in step order."""
        steps, n_sphere, n_body, coul_s, coul_b = [], [], [], [], []
        handovers, new_contacts, body_time = 0, 0, 0.0
        ep_key, ep_step, ep_delta = [], [], []
        prev_step, prev_s, prev_b = None, None, None
        for step, rows in dumps:
            rows = rows[rows[:, 12] > 0] if len(rows) else rows
            ratio = self.spring_ratio(rows)
            at_limit = ratio >= 1 - self.slack
            skey = _pair_keys(rows[:, 0], rows[:, 1])
            bkey = _pair_keys(rows[:, 13], rows[:, 14])
            bodies = np.unique(bkey)
            bodies_at_limit = np.unique(bkey[at_limit])
            steps.append(step)
            n_sphere.append(len(rows))
            n_body.append(len(bodies))
            coul_s.append(int(at_limit.sum()))
            coul_b.append(len(bodies_at_limit))
            ep_key.append(skey)
            ep_step.append(np.full(len(skey), step, dtype=np.int64))
            ep_delta.append(rows[:, 12])
            if prev_step is not None and step - prev_step == self.every:
                new = ~np.isin(skey, prev_s)
                persisting_body = np.isin(bkey, prev_b)
                handovers += int((new & persisting_body).sum())
                new_contacts += int(new.sum())
                body_time += len(np.intersect1d(bodies, prev_b)) * self.every * self.dt
            prev_step, prev_s, prev_b = step, skey, bodies
        if not steps:
            raise ContactDumpError("no contact dumps")
        self._steps = np.array(steps)
        self._n_sphere, self._n_body = np.array(n_sphere), np.array(n_body)
        self._coul_s, self._coul_b = np.array(coul_s), np.array(coul_b)
        self._handovers, self._new, self._body_time = handovers, new_contacts, body_time
        key, at, delta = np.concatenate(ep_key), np.concatenate(ep_step), np.concatenate(ep_delta)
        order = np.lexsort((at, key))
        key, at, delta = key[order], at[order], delta[order]
        gap = np.ones(len(key), bool)
        gap[1:] = (key[1:] != key[:-1]) | (at[1:] != at[:-1] + self.every)  # a new episode
        starts = np.flatnonzero(gap)
        self._impact = np.maximum.reduceat(delta, starts) / self.radius if len(starts) else np.zeros(0)
        self._overlap = delta / self.radius
        self._done = True
        return self

    def _need(self):
        if not self._done:
            raise RuntimeError("call compute() first")

    @property
    def steps(self) -> np.ndarray:
        self._need()
        return self._steps

    @property
    def coulomb_fraction(self) -> float:
        """Share of sphere contacts at the Coulomb limit, over every dump."""
        self._need()
        return float(self._coul_s.sum() / max(1, self._n_sphere.sum()))

    @property
    def coulomb_fraction_bodies(self) -> float:
        """Share of body-body contacts with at least one sphere contact at the Coulomb limit."""
        self._need()
        return float(self._coul_b.sum() / max(1, self._n_body.sum()))

    @property
    def handover_rate(self) -> float:
        """Handovers per second of body-body contact (1/s)."""
        self._need()
        return self._handovers / self._body_time if self._body_time > 0 else float("nan")

    @property
    def handover_share(self) -> float:
        """Share of new sphere contacts that begin inside an existing body-body contact."""
        self._need()
        return self._handovers / self._new if self._new else float("nan")

    @property
    def handovers(self) -> int:
        self._need()
        return self._handovers

    @property
    def impact_overlap(self) -> np.ndarray:
        """Largest delta / r of each sphere-contact episode."""
        self._need()
        return self._impact

    @property
    def overlap(self) -> np.ndarray:
        """delta / r of every sphere contact of every dump."""
        self._need()
        return self._overlap

    @property
    def sphere_contacts_per_dump(self) -> float:
        self._need()
        return float(self._n_sphere.mean())

    @property
    def body_contacts_per_dump(self) -> float:
        self._need()
        return float(self._n_body.mean())

    def summary(self) -> dict:
        """The headline numbers as JSON-ready floats."""
        q = np.percentile(self.impact_overlap, [50, 95, 99, 100]) if len(self.impact_overlap) else [np.nan] * 4
        return {
            "dumps": int(len(self.steps)), "sphere_contacts_per_dump": self.sphere_contacts_per_dump,
            "body_contacts_per_dump": self.body_contacts_per_dump,
            "coulomb_fraction": self.coulomb_fraction, "coulomb_fraction_bodies": self.coulomb_fraction_bodies,
            "handovers": self.handovers, "handover_rate_per_s": self.handover_rate,
            "handover_share": self.handover_share,
            "impact_overlap_p50": float(q[0]), "impact_overlap_p95": float(q[1]),
            "impact_overlap_p99": float(q[2]), "impact_overlap_max": float(q[3]),
            "episodes": int(len(self.impact_overlap)),
        }
