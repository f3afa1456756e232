"""trace.py: the recorded fields, their blank values, and fields declared by constraints."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli.trace import TRACE_FIELDS, FieldSpec, QPStatus, Trace, allocate_traces, check_fields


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
