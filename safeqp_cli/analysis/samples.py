"""Flat per-sample records of a list of traces, shared by the tables and the figures.

Pure numpy. One record per (scenario, sample k, obstacle) with an approaching point
(``impact_samples``), or per (scenario, sample k, obstacle, link) in contact
(``contact_samples``). Only recorded samples count: after a divergence the trace
holds NaN (``t`` is NaN there) and those samples never form records.

Attribution convention: an excess at sample k is attributed to the step k-1 -> k,
because the QP row built at sample k-1 was meant to prevent it. So every ``step_*``
and ``prev_*`` quantity of a record at k is taken at k-1 (NaN at k = 0, or where the
quantity did not exist at k-1, e.g. no approaching point):

    step_q       |q_k - q_(k-1)|                 [rad]
    step_dq      |dq_k - dq_(k-1)|               [rad/s]
    prev_clip    |tau_qp - tau| at k-1           [N m]  (0: the row's torque was not clipped)
    prev_jacobian_norm, prev_mass                |J_ap|, m_ap of the row at k-1
    link_change  link_k - link_(k-1)             [-]   (approaching point's link, same obstacle)

``jacobian_norm``, ``mass`` and ``clip`` without prefix are those of the record's own
sample k (the row built at k and whether its torque was clipped).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..trace import Trace


class Samples(dict):
    """Equal-length 1-D arrays by name; ``rec.name`` reads ``rec["name"]``."""

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    @property
    def count(self) -> int:
        """Number of records."""
        return len(next(iter(self.values()))) if self else 0

    def where(self, mask: np.ndarray) -> Samples:
        """The records where ``mask`` is true."""
        return Samples({name: values[mask] for name, values in self.items()})


def recorded(trace: Trace) -> np.ndarray:
    """Mask of the samples that were simulated (False after a divergence), (S,)."""
    return np.isfinite(trace.arrays["t"])


def _step_norm(values: np.ndarray) -> np.ndarray:
    """|x_k - x_(k-1)| per sample, NaN at k = 0, (S,)."""
    out = np.full(len(values), np.nan)
    out[1:] = np.linalg.norm(np.diff(values, axis=0), axis=1)
    return out


def _clip_norm(trace: Trace) -> np.ndarray:
    """|tau_qp - tau| per sample [N m], (S,)."""
    return np.linalg.norm(trace.arrays["tau_qp"] - trace.arrays["tau"], axis=1)


def _previous(values: np.ndarray, k: np.ndarray, *index: np.ndarray) -> np.ndarray:
    """values[k - 1, *index], NaN where k = 0."""
    out = np.full(len(k), np.nan)
    has = k > 0
    out[has] = values[(k[has] - 1, *(i[has] for i in index))]
    return out


_BOOL_NAMES = ("first", "degenerate")


def _concat(parts: list[dict[str, np.ndarray]], names: Sequence[str]) -> Samples:
    if not parts:
        return Samples({name: np.zeros(0, dtype=bool if name in _BOOL_NAMES else float) for name in names})
    return Samples({name: np.concatenate([p[name] for p in parts]) for name in names})


IMPACT_NAMES = (
    "scenario", "sample", "obstacle", "excess", "energy", "limit", "distance",
    "jacobian_norm", "mass", "link", "clip",
    "step_q", "step_dq", "prev_clip", "prev_jacobian_norm", "prev_mass", "link_change",
)  # fmt: skip

CONTACT_NAMES = ("scenario", "sample", "obstacle", "link", "force", "limit", "excess", "distance", "first",
                 "degenerate", "step_q")

#: The records' quantities that need the joint trajectory and torques (q, dq, tau, tau_qp): with
#: ``steps=False`` the records leave them out, and those fields need not be read.
STEP_NAMES = ("clip", "step_q", "step_dq", "prev_clip")


def impact_samples(traces: Sequence[Trace], steps: bool = True) -> Samples:
    """One record per (scenario, sample, obstacle) with an approaching point.

    ``excess`` = E_imp - E_lim [J]; see the module docstring for the step quantities (``steps=False``:
    without those of STEP_NAMES, which need q, dq, tau and tau_qp).
    """
    parts = []
    for index, trace in enumerate(traces):
        a = trace.arrays
        energy = a["approach_energy"]
        k, j = np.nonzero(~np.isnan(energy) & recorded(trace)[:, None])
        link = a["approach_link"]
        part = {
            "scenario": np.full(len(k), index), "sample": k, "obstacle": j,
            "excess": energy[k, j] - a["approach_energy_limit"][k, j],
            "energy": energy[k, j], "limit": a["approach_energy_limit"][k, j],
            "distance": a["approach_distance"][k, j],
            "jacobian_norm": a["approach_jacobian_norm"][k, j], "mass": a["approach_mass"][k, j],
            "link": link[k, j],
            "prev_jacobian_norm": _previous(a["approach_jacobian_norm"], k, j),
            "prev_mass": _previous(a["approach_mass"], k, j),
            "link_change": link[k, j] - _previous(link, k, j),
        }  # fmt: skip
        if steps:
            clip = _clip_norm(trace)
            part.update(clip=clip[k], step_q=_step_norm(a["q"])[k], step_dq=_step_norm(a["dq"])[k],
                        prev_clip=_previous(clip, k))
        parts.append(part)
    return _concat(parts, _names(IMPACT_NAMES, steps))


def _names(names: Sequence[str], steps: bool) -> tuple[str, ...]:
    return tuple(names) if steps else tuple(n for n in names if n not in STEP_NAMES)


def contact_samples(traces: Sequence[Trace], force_safe, excluded: Sequence[int] = (), steps: bool = True) -> Samples:
    """One record per (scenario, sample, obstacle, link) in contact; scenarios in ``excluded`` left out.

    ``force_safe`` is F_safe [N], or one per part of the human (``obstacles.part_table``, (P,)): the
    sphere j of a trace is part j mod P. ``limit`` is the record's F_safe, ``excess`` = F - F_safe [N].
    ``first`` marks a link's first sample of a contact episode (in contact at k and not at k-1, or at
    k = 0); ``degenerate`` marks a degenerate contact Jacobian; ``step_q`` = |q_k - q_(k-1)| [rad]
    (left out with ``steps=False``).
    """
    parts = []
    skip = set(int(i) for i in excluded)
    for index, trace in enumerate(traces):
        if index in skip:
            continue
        a = trace.arrays
        force = a["contact_force"]
        k, j, link = np.nonzero(~np.isnan(force) & recorded(trace)[:, None, None])
        first = np.isnan(_previous(force, k, j, link))
        limit = np.full(len(k), force_safe, dtype=float) if np.ndim(force_safe) == 0 else \
            np.asarray(force_safe, dtype=float)[j % len(force_safe)]
        part = {
            "scenario": np.full(len(k), index), "sample": k, "obstacle": j, "link": link + 1,
            "force": force[k, j, link], "limit": limit, "excess": force[k, j, link] - limit,
            "distance": a["contact_distance"][k, j, link], "first": first,
            "degenerate": a["contact_degenerate"][k, j, link] == 1,
        }  # fmt: skip
        if steps:
            part["step_q"] = _step_norm(a["q"])[k]
        parts.append(part)
    return _concat(parts, _names(CONTACT_NAMES, steps))


def contact_sample_mask(trace: Trace) -> np.ndarray:
    """Samples at which any link touches any obstacle, (S,)."""
    force = trace.arrays["contact_force"]
    in_contact = ~np.isnan(force).reshape(len(force), -1)
    return in_contact.any(axis=1) & recorded(trace)


def start_contact_samples(trace: Trace) -> int:
    """Length of the contact a scenario starts in: the samples from k = 0 up to the first at which no
    link touches any obstacle (0: it starts free; every recorded sample: it never comes free).

    A robot that starts touching or inside the human did not approach that contact under its rows:
    what happens in this stretch follows from the start (deep inside a link's capsule, no torque
    within the limits may leave it below F_safe), so the analysis counts it apart."""
    touching = contact_sample_mask(trace)
    free = np.flatnonzero(~touching)
    return int(free[0]) if free.size else len(touching)


def from_start_contact(records: Samples, ends: np.ndarray) -> np.ndarray:
    """Per record (``impact_samples`` or ``contact_samples`` of some traces): whether its sample lies in the
    contact its scenario starts in; ``ends``: ``start_contact_samples`` of each of those traces, (N,)."""
    if not records.count:
        return np.zeros(0, dtype=bool)
    return records.sample.astype(int) < np.asarray(ends, dtype=int)[records.scenario.astype(int)]
