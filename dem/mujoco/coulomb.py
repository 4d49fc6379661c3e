"""How many of a MuJoCo column's contacts sit at the Coulomb limit |F_t| = mu F_n.

With elliptic cones and condim 3, ``mj_contactForce`` gives a contact's force in its contact
frame: the normal component first, the two tangential ones next (N).  A contact is counted when
it carries a normal force (F_n > 0); it is *at the limit* when |F_t| >= (1 - tol) mu F_n (it
slides, or is about to) and *above* it when |F_t| > (1 + tol) mu F_n (which the elliptic cone
forbids, so that count should be ~0), mu being the contact's own coefficient (after the geoms'
priority).  Staple-staple and staple-plate contacts are counted apart; the tube's, while it
stands, are not counted.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: the kinds of contact counted, in the order of contacts.csv's ``kind`` index
KINDS = ("staple", "plate")
#: contacts.csv's columns
COLUMNS = ("period", "t", "kind", "contacts", "at_limit", "above_limit", "mean_ratio")
#: relative tolerance of "at" and "above" the limit
TOLERANCE = 1e-3


@dataclass(frozen=True)
class CoulombCount:
    """Of ``contacts`` contacts carrying a normal force: ``at_limit`` with |F_t| >= (1 - tol) mu F_n,
    ``above_limit`` with |F_t| > (1 + tol) mu F_n, and the mean of |F_t| / (mu F_n) (NaN if none)."""

    contacts: int
    at_limit: int
    above_limit: int
    mean_ratio: float


@dataclass(frozen=True)
class ContactForces:
    """One kind's contacts carrying a normal force: ``normal`` F_n (n,) N, ``tangential`` (n, 2) N
    along the contact frame's two tangents, ``mu`` (n,), ``frame`` (n, 3, 3) its rows the normal
    and the two tangents in world axes."""

    normal: np.ndarray
    tangential: np.ndarray
    mu: np.ndarray
    frame: np.ndarray

    def ratios(self) -> np.ndarray:
        """|F_t| / (mu F_n) of each contact."""
        return np.hypot(self.tangential[:, 0], self.tangential[:, 1]) / (self.mu * self.normal)

    def world_total(self) -> np.ndarray:
        """The sum of the contacts' forces in world axes (N), each as its contact frame orients it
        (MuJoCo's normal points from the contact's first geom to its second: for a staple on the
        plate, the force with which the staple presses on the plate)."""
        f = np.column_stack([self.normal, self.tangential])
        return np.einsum("ni,nij->j", f, self.frame)


def contact_forces(sm, data) -> dict[str, ContactForces]:
    """The staple-staple and staple-plate contacts of ``data`` that carry a normal force, as the
    last step's solver (and noslip pass) left them (no new ``mj_forward``)."""
    import mujoco

    staple = sm.staple_of_geom()
    rows: dict[str, list] = {kind: [] for kind in KINDS}
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        if c.exclude != 0 or c.efc_address < 0:
            continue
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        s1, s2 = staple[g1] >= 0, staple[g2] >= 0
        if s1 and s2:
            kind = "staple"
        elif (s1 or s2) and sm.plate_geom in (g1, g2):
            kind = "plate"
        else:
            continue
        mujoco.mj_contactForce(sm.model, data, i, f6)
        mu = float(c.friction[0])
        if f6[0] > 0 and mu > 0:
            rows[kind].append((f6[0], f6[1], f6[2], mu, *np.asarray(c.frame, float)))
    out = {}
    for kind, r in rows.items():
        a = np.array(r, float).reshape(-1, 13)
        out[kind] = ContactForces(a[:, 0], a[:, 1:3], a[:, 3], a[:, 4:].reshape(-1, 3, 3))
    return out


def friction_ratios(sm, data) -> dict[str, np.ndarray]:
    """|F_t| / (mu F_n) of every counted contact of ``data``, by kind (:func:`contact_forces`)."""
    return {kind: forces.ratios() for kind, forces in contact_forces(sm, data).items()}


def count(ratios: np.ndarray, tol: float = TOLERANCE) -> CoulombCount:
    """The :class:`CoulombCount` of one kind's ratios."""
    return CoulombCount(int(ratios.size), int(np.sum(ratios >= 1 - tol)), int(np.sum(ratios > 1 + tol)),
                        float(ratios.mean()) if ratios.size else float("nan"))


def coulomb_counts(sm, data, tol: float = TOLERANCE) -> dict[str, CoulombCount]:
    """{kind: CoulombCount} of ``data``'s contacts (:func:`friction_ratios`)."""
    return {kind: count(r, tol) for kind, r in friction_ratios(sm, data).items()}


def shares(rows) -> dict:
    """Over contacts.csv's rows (a DataFrame with :data:`COLUMNS`, ``kind`` by name): for each
    kind, the contacts counted over all rows and the shares of them at and above the limit."""
    out = {}
    for kind in KINDS:
        sel = rows[rows["kind"] == kind]
        n = int(sel["contacts"].sum())
        out[kind] = {"contacts": n,
                     "at_limit_share": float(sel["at_limit"].sum() / n) if n else None,
                     "above_limit_share": float(sel["above_limit"].sum() / n) if n else None}
    return out
