"""Linear inequality rows ``A x <= b``, and their one mapping from the torque to the acceleration.

Every safety constraint writes its rows in one canonical form, on the actuator torque
tau [N m] applied over the step. The QP's decision variable is tau (paper eq. 24, 25)
or the joint acceleration ddq (eq. 23, 26); ``ConstraintRows.in_acceleration`` is the
only place where rows change variable, through ddq = M^-1 (tau + tau_e - gamma).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

import numpy as np

Formulation = Literal["torque", "acceleration"]
#: The QP's decision variables: the values of ``Formulation``.
FORMULATIONS: tuple[str, ...] = ("torque", "acceleration")


def check_formulation(formulation: str) -> None:
    """Raise ValueError unless ``formulation`` is "torque" or "acceleration" (a library caller's typo would
    otherwise read as the other form)."""
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation {formulation!r}: expected 'torque' or 'acceleration'")


@dataclass(frozen=True)
class ConstraintRows:
    """Rows ``A x <= b``.

    Attributes:
        A: (m, nv); units of b per unit of x.
        b: (m,).
        variable: the decision variable x: ``"torque"`` [N m] or ``"acceleration"`` [rad/s^2].
    """

    A: np.ndarray
    b: np.ndarray
    variable: Formulation

    def __post_init__(self) -> None:
        check_formulation(self.variable)

    @staticmethod
    def empty(nv: int, variable: Formulation) -> ConstraintRows:
        """No rows: one shared instance per (nv, variable), immutable (frozen, read-only
        zero-size arrays), since every step of a simulation asks for it several times."""
        return _empty_rows(nv, variable)

    @staticmethod
    def stacked(parts: Iterable[ConstraintRows], nv: int, variable: Formulation = "torque") -> ConstraintRows:
        """The rows of ``parts`` one after the other (none: ``empty(nv, variable)``)."""
        rows = ConstraintRows.empty(nv, variable)
        for part in parts:
            rows = rows.stack(part)
        return rows

    @property
    def count(self) -> int:
        """Number of rows."""
        return len(self.b)

    def stack(self, other: ConstraintRows) -> ConstraintRows:
        """These rows followed by ``other``'s."""
        if other.variable != self.variable:
            raise ValueError(f"cannot stack {self.variable} rows with {other.variable} rows")
        if other.count == 0:
            return self
        if self.count == 0:
            return other
        return ConstraintRows(np.concatenate([self.A, other.A]), np.concatenate([self.b, other.b]), self.variable)

    def violation(self, x: np.ndarray) -> np.ndarray:
        """max(A x - b, 0) per row."""
        return np.maximum(self.A @ x - self.b, 0.0)

    def in_acceleration(self, mass_matrix: np.ndarray, torque_offset: np.ndarray) -> ConstraintRows:
        """These torque rows on x = ddq, where tau = M ddq + c, c = ``torque_offset`` = gamma - tau_e [N m].

        A tau <= b becomes (A M) ddq <= b + A (tau_e - gamma).
        """
        if self.variable != "torque":
            raise ValueError(f"rows on the {self.variable} cannot be mapped to the acceleration")
        if self.count == 0:
            return ConstraintRows.empty(self.A.shape[1], "acceleration")
        return ConstraintRows(self.A @ mass_matrix, self.b + self.A @ -torque_offset, "acceleration")

    def largest_violation(self, tau: np.ndarray) -> float:
        """max over rows of (A tau - b) / |A|, at least 0: how far [N m] the torque ``tau`` lies
        outside the rows' half-spaces, each row scaled to unit norm (zero rows ignored)."""
        if self.count == 0:
            return 0.0
        excess = self.A @ tau - self.b
        if not excess.max() > 0:  # the usual case, decided without the norms
            return 0.0
        norms = np.linalg.norm(self.A, axis=1)
        keep = norms > 0
        if not keep.any():
            return 0.0
        return max(float(np.max(excess[keep] / norms[keep])), 0.0)


@functools.lru_cache(maxsize=None)
def _empty_rows(nv: int, variable: Formulation) -> ConstraintRows:
    return ConstraintRows(read_only(np.zeros((0, nv))), read_only(np.zeros(0)), variable)


def read_only(values: np.ndarray) -> np.ndarray:
    """A read-only view of ``values`` (taken over, not copied) for a shared immutable instance.

    A view, because an array that owns its data could still be resized in place.
    """
    values.flags.writeable = False
    return values.view()
