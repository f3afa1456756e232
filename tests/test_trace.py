"""trace.py: the recorded fields, their blank values, and fields declared by constraints."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli.trace import TRACE_FIELDS, FieldSpec, QPStatus, Trace, allocate_traces, check_fields, truncated


def test_declared_fields_are_allocated_with_their_shapes_and_blanks():
    extra = (FieldSpec("rows", "1", "(S,)", "rows", "int16"), FieldSpec("margin", "m/s", "(S, K)", "margin"),
             FieldSpec("per_link", "N", "(S, K, L)", "force"))
    shared, traces = allocate_traces(2, 5, 6, [1, 3], 4, extra)
    for trace, k in zip(traces, (1, 3)):
        assert trace.fields == TRACE_FIELDS + extra
        assert trace["rows"].shape == (5,) and trace["rows"].dtype == np.int16 and not trace["rows"].any()
        assert trace["margin"].shape == (5, k) and np.isnan(trace["margin"]).all()
        assert trace["per_link"].shape == (5, k, 4)
        assert np.all(trace.qp_status == QPStatus.NO_QP) and np.isnan(trace.qp_slack).all()
    assert "rows" not in shared  # declared fields are per trace, recorded where the constraint ran
    single = Trace.allocate(5, 6, 2, 4, extra)
    assert single["margin"].shape == (5, 2)


def test_bad_declarations_are_refused():
    with pytest.raises(ValueError, match="declared twice: q"):
        check_fields(TRACE_FIELDS + (FieldSpec("q", "rad", "(S, n)", "again"),))
    with pytest.raises(ValueError, match="shape"):
        check_fields((FieldSpec("x", "1", "(S, 7)", "bad"),))


#: The success test of the hand-made traces below: 3 samples within 1 cm, approaching at most 1 cm/s.
SUCCESS = dict(tolerance=0.01, velocity=0.01, success_samples=3)


def _arriving_trace(samples: int, at_goal: slice, diverged_after: int | None = None) -> Trace:
    """A trace whose end point meets the success condition at the samples ``at_goal`` only; diverged after
    sample ``diverged_after`` (its later samples NaN, as the loop leaves them)."""
    trace = Trace.allocate(samples, 6, 1, 6)
    trace.t[:] = np.arange(samples) * 0.002
    trace.goal_error[:], trace.goal_velocity[:] = 0.5, 0.0
    trace.goal_error[at_goal] = 0.005
    if diverged_after is not None:
        trace.t[diverged_after + 1:] = np.nan
        trace.goal_error[diverged_after + 1:] = np.nan
        trace.status, trace.message = "diverged", "joint speed ..."
    return trace


def test_truncated_judges_the_success_test_at_its_new_last_samples():
    trace = _arriving_trace(20, slice(5, 10))  # at the goal for samples 5-9, gone again after
    assert not truncated(trace, 20, **SUCCESS).goal_reached
    assert truncated(trace, 10, **SUCCESS).goal_reached and truncated(trace, 8, **SUCCESS).goal_reached
    assert not truncated(trace, 7, **SUCCESS).goal_reached  # samples 4-6: not all at the goal
    short = truncated(trace, 10, **SUCCESS)
    assert short.samples == 10 and all(np.shares_memory(short[n], trace[n]) for n in ("t", "q", "contact_force"))
    assert short.fields == trace.fields and short.status == "completed"
    with pytest.raises(ValueError, match="cannot keep 21 samples of a trace of 20"):
        truncated(trace, 21, **SUCCESS)
    # A trace read without its goal fields (store.read_run(fields=...)) cannot pass the test.
    bare = Trace({n: v for n, v in trace.arrays.items() if n not in ("goal_error", "goal_velocity")})
    assert not truncated(bare, 10, **SUCCESS).goal_reached and truncated(bare, 10, **SUCCESS).samples == 10


def test_truncated_keeps_a_divergence_only_if_it_happened_within_the_kept_samples():
    trace = _arriving_trace(20, slice(5, 10), diverged_after=12)
    before = truncated(trace, 10, **SUCCESS)
    assert (before.status, before.message, before.goal_reached) == ("completed", "", True)
    # Sample 12 is the last simulated: a 13-sample run would have stopped there without judging its step.
    assert truncated(trace, 13, **SUCCESS).status == "completed"
    after = truncated(trace, 14, **SUCCESS)
    assert (after.status, after.message, after.goal_reached) == ("diverged", "joint speed ...", False)
