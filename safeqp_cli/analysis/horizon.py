"""Runs judged at an earlier horizon: the first T seconds of each trace, as a T-second run records them.

``safeqp compare --until T`` compares runs over 0 <= t <= T only. A run simulated for longer than the
5 s of the paper's success test thus also gives its 5-s comparison, bit for bit, and shows when the
goals arrive that the test misses (docs/horizon.md).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..config import Config
from ..trace import Trace, truncated

#: |T / dt - round(T / dt)| above which a horizon T [s] is not a whole number of time steps
#: (the tolerance of ``simulation.duration``'s own check).
STEP_TOL = 1e-6


def horizon_samples(config: Config, seconds: float) -> int:
    """Samples t = k dt with t <= ``seconds`` [s] of a run of ``config``.

    Raises:
        ValueError: ``seconds`` is not positive, not a whole number of the run's steps, or beyond its duration.
    """
    sim = config.simulation
    steps = seconds / sim.dt
    if not seconds > 0:
        raise ValueError(f"a horizon must be positive, got {seconds:g} s")
    if abs(steps - round(steps)) > STEP_TOL:
        raise ValueError(f"{seconds:g} s is not a whole number of the run's time steps (dt = {sim.dt:g} s)")
    if round(steps) + 1 > sim.samples:
        raise ValueError(f"{seconds:g} s is beyond the run's simulated {sim.duration:g} s")
    return int(round(steps)) + 1


def judged_at(traces: Sequence[Trace], config: Config, seconds: float) -> list[Trace]:
    """``traces`` of a run of ``config`` judged over 0 <= t <= ``seconds`` (``trace.truncated``)."""
    samples, sc = horizon_samples(config, seconds), config.scenarios
    return [truncated(t, samples, sc.success_tolerance, sc.success_velocity, sc.success_samples) for t in traces]
