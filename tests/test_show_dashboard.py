"""The scenario dashboard: its curves are the stored arrays, bitwise, and its marks are at exactly the right samples."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli.show import dashboard_figure, write_dashboard
from safeqp_cli.show.dashboard import OVER_MARKERS

from show_helpers import CONFIG, CONTACTS, ENERGY_OVER, TORQUE_LIMIT, synthetic_trace

ARMS = ("without", "with")
#: Dots per inch of the PNGs written here: small, so that the tests stay fast.
TEST_DPI = 30
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def traces():
    return {"without": synthetic_trace(1), "with": synthetic_trace(2, diverged_at=90)}


@pytest.fixture(scope="module")
def lines(traces):
    """{gid: Line2D} of the dashboard of both arms."""
    fig = dashboard_figure(traces, CONFIG, "synthetic, scenario 0", TORQUE_LIMIT)
    found = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            if line.get_gid():
                assert line.get_gid() not in found, line.get_gid()
                found[line.get_gid()] = line
    return found


def _same(a, b) -> bool:
    """Bitwise equal: same dtype, shape and bytes (NaN included)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _expected_curves(traces) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(x, y) of every curve the dashboard must draw: each stored column of each shown field."""
    out = {}
    for arm, tr in traces.items():
        a = tr.arrays
        out[f"{arm}:goal_error"] = (a["t"], a["goal_error"])
        for name in ("approach_distance", "approach_energy", "approach_energy_limit", "approach_link"):
            for j in range(a[name].shape[1]):
                out[f"{arm}:{name}:{j}"] = (a["t"], a[name][:, j])
        for j, link in zip(*np.nonzero(np.isfinite(a["contact_force"]).any(axis=0))):
            out[f"{arm}:contact_force:{j}:{link}"] = (a["t"], a["contact_force"][:, j, link])
    return out


def test_every_curve_is_the_stored_array(traces, lines):
    expected = _expected_curves(traces)
    assert len(expected) == 2 * (1 + 4 * 2 + len(CONTACTS))
    for gid, (x, y) in expected.items():
        assert gid in lines, gid
        assert _same(lines[gid].get_xdata(), x), gid
        assert _same(lines[gid].get_ydata(), y), gid
    curves = {g for g in lines if not any(m in g for m in ("_over", "contact_link", "torque_saturation"))}
    assert curves == set(expected)  # no curve drawn that is not a stored array


def test_over_limit_markers_are_at_exactly_the_samples_over_the_limit(traces, lines):
    for arm, tr in traces.items():
        a = tr.arrays
        for j in range(2):
            over = np.nonzero(a["approach_energy"][:, j] > a["approach_energy_limit"][:, j])[0]
            assert set(over) == set(ENERGY_OVER)  # the hand-set ones; the sample at the limit is not among them
            mark = lines[f"{arm}:energy_over:{j}"]
            assert _same(mark.get_xdata(), a["t"][over]) and _same(mark.get_ydata(), a["approach_energy"][over, j])
            assert mark.get_marker() == OVER_MARKERS[arm]
        for j, link, start, length in CONTACTS:
            force = a["contact_force"][:, j, link]
            over = np.nonzero(force > CONFIG.limits.force_safe)[0]
            gid = f"{arm}:force_over:{j}:{link}"
            if j == 0:
                assert len(over) == length // 2 - 1  # every other sample, but the one set to F_safe
                assert _same(lines[gid].get_xdata(), a["t"][over]) and _same(lines[gid].get_ydata(), force[over])
            else:
                assert len(over) == 0 and gid not in lines  # negative forces: nothing over


def test_contact_links_and_torque_saturation_are_marked_at_their_samples(traces, lines):
    for arm, tr in traces.items():
        a = tr.arrays
        for j, link, start, length in CONTACTS:
            assert _same(lines[f"{arm}:contact_link:{j}:{link}"].get_xdata(), a["t"][start : start + length])
        simulated = np.isfinite(a["t"])
        for i in range(6):
            clipped = np.nonzero((np.abs(a["tau_qp"][:, i]) > TORQUE_LIMIT[i]) & simulated)[0]
            assert clipped.size > 0
            assert _same(lines[f"{arm}:torque_saturation:{i}"].get_xdata(), a["t"][clipped])


def test_title_names_the_scenario_each_arm_s_goal_and_worst_excess(traces):
    fig = dashboard_figure(traces, CONFIG, "run.h5, scenario 7", TORQUE_LIMIT)
    title = fig._suptitle.get_text()
    a = traces["without"].arrays
    worst = np.nanmax(a["approach_energy"] - a["approach_energy_limit"])
    assert title.startswith("run.h5, scenario 7 (without, with)")
    assert "Without constraints: goal not reached" in title and "With constraints: goal reached (diverged)" in title
    assert f"{2 * len(ENERGY_OVER)} over, worst +{worst:.4g} J" in title


def test_write_dashboard_writes_a_png_of_one_arm(tmp_path, traces):
    path = tmp_path / "dash.png"
    fig = write_dashboard({"with": traces["with"]}, CONFIG, path, "one arm", TORQUE_LIMIT, dpi=TEST_DPI)
    assert path.read_bytes().startswith(PNG_SIGNATURE)
    gids = {line.get_gid() for ax in fig.axes for line in ax.get_lines()}
    assert "with:goal_error" in gids and not any(str(g).startswith("without:") for g in gids)


def test_a_trace_without_contact_or_approaching_point_still_draws(tmp_path):
    still = synthetic_trace(3)
    for name in ("approach_energy", "approach_energy_limit", "approach_distance", "approach_link", "contact_force"):
        still.arrays[name][:] = np.nan
    fig = write_dashboard({"without": still}, CONFIG, tmp_path / "still.png", "still", TORQUE_LIMIT, dpi=TEST_DPI)
    assert any(t.get_text() == "no contact" for ax in fig.axes for t in ax.texts)


def test_unknown_arm_is_refused():
    with pytest.raises(ValueError, match="arms must be among"):
        dashboard_figure({"maybe": synthetic_trace(1)}, CONFIG, "x", TORQUE_LIMIT)
