"""The paper's two-step packing algorithm for rigid particles on a hard floor.

Step (i), random sequential insertion: particles get a uniformly random
orientation and a uniformly random position inside the insertion box
``[0, lx) x [0, ly) x [0, height]`` (wholly inside it: floor at z = 0, top at
``height``); a placement that overlaps is rejected and a new one drawn.  After
``max_fail`` (10,000) consecutive rejections, step (ii) starts.  The number of
particles is whatever saturates the box, unless ``n_cap`` stops it earlier.

Step (ii), downward moves: a random particle tries a move of length ``D/10``
in a uniformly random direction of the lower hemisphere; moves that overlap
are undone.  It stops at steady state: the mean centre-of-mass height,
recorded once per sweep (one trial per particle on average), drops by less
than ``tol`` (default 0.01 D) between two consecutive blocks of ``block``
(default 50) sweeps.

Volume fraction:

* ``phi_f`` (the paper's): total particle volume / (lx ly h) with the pile
  height ``h = 2 <z_com>``, twice the mean centre-of-mass height, which is
  the thickness of a uniform slab with the same mean height;
* ``phi_f_surface``: the same with ``h`` = the mean top-surface height over
  a lateral grid of D x D columns;
* ``phi_bulk``: the solid fraction measured on a regular grid of points
  (spacing 0.4 D) in the slab ``h/4 <= z < 3h/4``, away from floor and surface.
"""
from __future__ import annotations

import math
import time

import numpy as np

from . import checks
from .compute import Compute, result
from .errors import InputError
from .geometry import Shape
from .mc import packing_kernels as _k
from .mc.kernels import seed_state

#: Documented defaults of the paper's algorithm.
PAPER_BOX = 52.0
PAPER_MAX_FAIL = 10_000
PAPER_STEP = 0.1  # in units of D

#: Largest side of the insertion box, in units of D.
MAX_BOX = 1000.0
#: Largest volume of the insertion box, in units of D^3 (70 paper boxes): the particle arrays are
#: allocated for the box filled with particles (box / v_p of them), the cell lists for its cells.
MAX_BOX_VOLUME = 1e7
#: Largest number of sweeps of step (ii) (its history is kept, 8 bytes a sweep).
MAX_SWEEPS = 10**7
#: Largest count of the other integer options (they are int64 in the kernels).
MAX_COUNT = 10**9


class Packing(Compute):
    """A packing of identical rigid particles made by the paper's algorithm.

    Parameters (lengths in units of the shape's D unless stated):
        lx, ly, height: insertion box; defaults 52 D each (the paper's cube).
        periodic: lateral periodic boundaries (default) or hard walls.
        max_fail: consecutive rejections that end step (i) (10,000).
        n_cap: optional cap on the number of particles inserted.
        step: move length, in units of D (0.1).
        rotate: maximum rotation angle per move, in radians (0: translations
            only, as in the paper).
        block, tol: steady-state rule (see module doc); tol in units of D.
        max_sweeps: hard limit on step (ii); ``converged`` tells if it was hit.
        skin, chunk_len: neighbour-list skin and broad-phase chunk length, in
            units of D; they change speed only, never the result (the same seed
            gives the same packing).  Default skin: 1 D, or 2 (step + rotate
            R_max) + 0.6 D when rotating.
    """

    def __init__(
        self,
        shape: Shape,
        lx: float | None = None,
        ly: float | None = None,
        height: float | None = None,
        periodic: bool = True,
        max_fail: int = PAPER_MAX_FAIL,
        n_cap: int | None = None,
        step: float = PAPER_STEP,
        rotate: float = 0.0,
        block: int = 50,
        tol: float = 0.01,
        max_sweeps: int = 200_000,
        skin: float | None = None,
        chunk_len: float = 2.0,
    ):
        D = shape.D
        self.shape = shape
        box = {}
        for name, value in (("lx", lx), ("ly", ly), ("height", height)):
            box[name] = checks.in_range(name, PAPER_BOX * D if value is None else value, 0.0, MAX_BOX, lo_open=True,
                                  unit="D", scale=D)
        self.lx, self.ly, self.height = box["lx"], box["ly"], box["height"]
        volume = self.lx * self.ly * self.height / D**3
        if volume > MAX_BOX_VOLUME:
            raise InputError(f"lx * ly * height must be <= {MAX_BOX_VOLUME:g} D^3 (the particle arrays and cell "
                             f"lists grow with the box), got {volume:.4g} D^3")
        self.periodic = bool(periodic)
        self.max_fail = checks.count("max_fail", max_fail, maximum=MAX_COUNT)
        self.n_cap = None if n_cap is None else checks.count("particles", n_cap, maximum=MAX_COUNT)
        self.step = checks.positive("step", step) * D
        self.rotate = checks.positive("rotate", rotate, allow_zero=True)
        self.block = checks.count("block", block, maximum=MAX_SWEEPS)
        self.tol = checks.positive("tol", tol) * D
        self.max_sweeps = checks.count("max_sweeps", max_sweeps, maximum=MAX_SWEEPS)
        rmax = float(np.max(np.linalg.norm(shape.segments, axis=2)))
        reach = self.step + self.rotate * rmax  # largest end-point move of one trial
        if skin is None:  # 1 D, or enough to re-list every few accepted rotations
            skin = max(1.0 * D, 2 * reach + 0.6 * D) / D
        self.skin = checks.positive("skin", skin) * D
        self.chunk_len = checks.positive("chunk_len", chunk_len) * D
        if self.skin <= 2 * reach:
            raise InputError(f"skin must be > {2 * reach / D:.4g} D (twice the largest end-point move of one trial), got {self.skin / D:g} D")
        size = shape.contact_range  # the particle's extent in any orientation
        if self.height < size:
            raise InputError(f"height must be >= {size:.4g} (2 R_b + D: the particle must fit), got {self.height:g}")
        if self.periodic and shape.region is not None:
            # unique minimum images of segment pairs within D + skin; the polygon
            # entanglement kernel tests every image, so the particle may span more
            need = 2 * (float(shape.segment_lengths.max()) + D + self.skin)
        elif self.periodic:  # unique minimum images: segment pairs within D + skin, and entanglement partners
            need = 2 * max(float(shape.segment_lengths.max()) + D + self.skin, 2 * shape.bounding_radius)
        else:
            need = size
        for name, value in (("lx", self.lx), ("ly", self.ly)):
            if value < need:
                what = "twice the reach of a periodic image" if self.periodic else "2 R_b + D"
                raise InputError(f"{name} must be >= {need:.4g} ({what}), got {value:g}")

    # ------------------------------------------------------------ internals
    def _chunks(self):
        body = self.shape.segments
        seg_idx, t0, t1, half = [], [], [], []
        for s, L in enumerate(self.shape.segment_lengths):
            m = max(1, int(math.ceil(L / self.chunk_len - 1e-9)))
            for k in range(m):
                seg_idx.append(s)
                t0.append(k / m)
                t1.append((k + 1) / m)
                half.append(0.5 * L / m)
        return (
            np.ascontiguousarray(body, dtype=np.float64),
            np.array(seg_idx, np.int64),
            np.array(t0),
            np.array(t1),
            np.array(half),
        )

    def _grid(self, cell: float | None = None):
        """Cell-list geometry; the default cell fits a chunk pair within D + skin."""
        if cell is None:
            cell = self.chunk_len + self.shape.D + self.skin
        cell *= 1.0 + 1e-9
        ncx = max(3, int(self.lx // cell))
        ncy = max(3, int(self.ly // cell))
        ncz = max(1, int(self.height // cell))
        return np.array(
            [self.lx, self.ly, self.height, self.lx / ncx, self.ly / ncy, self.height / ncz, ncx, ncy, ncz],
            dtype=np.float64,
        )

    # -------------------------------------------------------------- compute
    def compute(self, seed: int = 0, key: tuple[int, ...] = ()) -> "Packing":
        """Run both steps with the random stream (seed, key)."""
        shape = self.shape
        D = shape.D
        body, ch_seg, ch_t0, ch_t1, ch_half = self._chunks()
        grid = self._grid()  # Verlet-list cells: a chunk pair within D + skin
        grid_insert = self._grid(self.chunk_len + D)  # insertion: within D
        nmax = int(self.lx * self.ly * self.height / shape.volume) + 2
        if self.n_cap is not None:
            nmax = min(nmax, self.n_cap)
        ns, nch = body.shape[0], len(ch_seg)
        pos = np.zeros((nmax, 3))
        quat = np.zeros((nmax, 4))
        seg = np.zeros((nmax, ns, 2, 3))
        head = np.empty(int(grid_insert[6] * grid_insert[7] * grid_insert[8]), np.int64)
        nxt = np.empty(nmax * nch, np.int64)
        cen = np.empty((nmax * nch, 3))
        state = seed_state(seed, *key)
        cap = nmax if self.n_cap is None else self.n_cap

        t0 = time.perf_counter()
        n, attempts = _k._insert(
            body, ch_seg, ch_t0, ch_t1, ch_half, D, grid_insert, self.periodic, self.max_fail, cap,
            pos, quat, seg, head, nxt, cen, state,
        )
        t1 = time.perf_counter()
        pos, quat, seg = pos[:n].copy(), quat[:n].copy(), seg[:n].copy()
        phi_insert = n * shape.volume / (self.lx * self.ly * self.height)
        acap = 32
        while True:  # a neighbour list that overflows is retried, identically, with more room
            p_, q_, s_, st_ = pos.copy(), quat.copy(), seg.copy(), state.copy()
            hist, trials, accepted, relists, converged, status = _k._settle(
                body, ch_seg, ch_t0, ch_t1, ch_half, D, grid, self.periodic, n, p_, q_, s_, st_,
                self.step, self.rotate, self.skin, self.block, self.tol, self.max_sweeps, acap,
            )
            if status == 0:
                break
            acap *= 2
        pos, quat, seg = p_, q_, s_
        t2 = time.perf_counter()

        z_mean = float(pos[:, 2].mean())
        h_com = 2.0 * z_mean
        top = _k._surface_heights(seg, n, self.lx, self.ly, D, D, self.periodic)
        h_surface = float(top.mean())
        vol = n * shape.volume
        area = self.lx * self.ly
        inside, total = _k._solid_fraction_grid(
            seg, n, ch_seg, ch_t0, ch_t1, self._grid(0.5 * (self.chunk_len + D)), self.periodic, D,
            0.25 * h_com, 0.75 * h_com, 0.4 * D,
        )
        t3 = time.perf_counter()
        self._results = {
            "positions": pos,
            "quaternions": quat,
            "segments": seg,
            "n_particles": int(n),
            "insert_attempts": int(attempts),
            "phi_insert": phi_insert,
            "pile_height": h_com,
            "pile_height_surface": h_surface,
            "phi_f": vol / (area * h_com),
            "phi_f_surface": vol / (area * h_surface),
            "phi_bulk": inside / total if total else float("nan"),
            "phi_bulk_points": int(total),
            "z_history": hist,
            "trial_moves": int(trials),
            "accepted_moves": int(accepted),
            "relists": int(relists),
            "converged": bool(converged),
            "sweeps": int(len(hist)),
            "seconds_insert": t1 - t0,
            "seconds_settle": t2 - t1,
            "seconds_measure": t3 - t2,
            "seconds": t3 - t0,
        }
        return self

    positions = result("positions", "Centre-of-mass positions (N, 3); x, y wrapped when periodic.")
    quaternions = result("quaternions", "Orientations (N, 4) as (w, x, y, z).")
    segments = result("segments", "World centre-line segments (N, ns, 2, 3), unwrapped about each COM.")
    n_particles = result("n_particles", "Number of particles inserted in step (i).")
    phi_f = result("phi_f", "Volume fraction with pile height 2 <z_com> (the default).")
    phi_f_surface = result("phi_f_surface", "Volume fraction with the mean surface height.")
    phi_bulk = result("phi_bulk", "Solid fraction of the slab h/4 <= z < 3h/4.")
    pile_height = result("pile_height", "Pile height h = 2 <z_com> (units of length).")
    z_history = result("z_history", "Mean COM height after each sweep of step (ii).")
    trial_moves = result("trial_moves", "Trial moves in step (ii).")
    accepted_moves = result("accepted_moves", "Accepted moves in step (ii).")
    converged = result("converged", "Whether the steady-state rule stopped step (ii).")
    seconds = result("seconds", "Wall time of compute() without compilation.")

    def summary(self) -> dict:
        """Scalar results, JSON-ready."""
        keys = [
            "n_particles", "insert_attempts", "phi_insert", "pile_height", "pile_height_surface", "phi_f",
            "phi_f_surface", "phi_bulk", "phi_bulk_points", "trial_moves", "accepted_moves", "relists",
            "converged", "sweeps", "seconds_insert", "seconds_settle", "seconds_measure", "seconds",
        ]
        return {k: self._result(k) for k in keys}
