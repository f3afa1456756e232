"""Linear inequality rows ``A x <= b``."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np

Formulation = Literal["torque", "acceleration"]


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

    @staticmethod
    def empty(nv: int, variable: Formulation) -> ConstraintRows:
        """No rows: one shared instance per (nv, variable), immutable (frozen, read-only
        zero-size arrays), since every step of a simulation asks for it several times."""
        return _empty_rows(nv, variable)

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
        return ConstraintRows(np.vstack([self.A, other.A]), np.concatenate([self.b, other.b]), self.variable)

    def violation(self, x: np.ndarray) -> np.ndarray:
        """max(A x - b, 0) per row."""
        return np.maximum(self.A @ x - self.b, 0.0)


@functools.lru_cache(maxsize=None)
def _empty_rows(nv: int, variable: Formulation) -> ConstraintRows:
    return ConstraintRows(read_only(np.zeros((0, nv))), read_only(np.zeros(0)), variable)


def read_only(values: np.ndarray) -> np.ndarray:
    """A read-only view of ``values`` (taken over, not copied) for a shared immutable instance.

    A view, because an array that owns its data could still be resized in place.
    """
    values.flags.writeable = False
    return values.view()
