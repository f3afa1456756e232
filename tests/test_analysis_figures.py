"""Figures 5-14 on synthetic traces: all files written, and the data each figure selects."""

from __future__ import annotations

import numpy as np
import pytest

from safeqp_cli import Config, Trace
from safeqp_cli.analysis import FIGURE_NAMES, make_figures
from safeqp_cli.analysis.figures import _panels

CONFIG = Config()
SAMPLES = 300
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MIN_PNG_BYTES = 5_000  # a 700 x 450 px figure with axes and text is far larger than this


def synthetic_trace(seed: int, contact: bool = True, degenerate: bool = False) -> Trace:
    """A trace with every recorded quantity varying, like a real run but built by hand."""
    rng = np.random.default_rng(seed)
    trace = Trace.allocate(SAMPLES, 3, 1, 3)
    a = trace.arrays
    dt = CONFIG.simulation.dt
    a["t"][:] = np.arange(SAMPLES) * dt
    a["q"][:] = np.cumsum(rng.normal(0, 0.01, (SAMPLES, 3)), axis=0)
    a["dq"][:] = rng.normal(0, 1, (SAMPLES, 3))
    a["tau_qp"][:] = rng.normal(0, 250, (SAMPLES, 3))
    a["tau"][:] = np.clip(a["tau_qp"], -320, 320)
    approaching = rng.random(SAMPLES) < 0.8
    distance = np.linspace(1.0, 0.0, SAMPLES)
    limit = 3.0 + 17.5 * np.maximum(distance - 0.1, 0)
    a["approach_distance"][:, 0] = np.where(approaching, distance, np.nan)
    a["approach_energy_limit"][:, 0] = np.where(approaching, limit, np.nan)
    a["approach_energy"][:, 0] = np.where(approaching, limit * rng.lognormal(-0.3, 1.0, SAMPLES), np.nan)
    jac = 10.0 ** rng.uniform(-4, 0, SAMPLES)
    a["approach_jacobian_norm"][:, 0] = np.where(approaching, jac, np.nan)
    a["approach_mass"][:, 0] = np.where(approaching, 2.0 / jac**2, np.nan)
    a["approach_link"][:, 0] = np.where(approaching, rng.integers(2, 5, SAMPLES), np.nan)
    if contact:
        for link, start in ((0, 200), (1, 230), (2, 260)):
            k = np.arange(start, start + 25)
            a["contact_force"][k, 0, link] = rng.normal(150, 60, len(k))
            a["contact_distance"][k, 0, link] = rng.uniform(0, CONFIG.human.radius, len(k))
            a["contact_degenerate"][k, 0, link] = int(degenerate)
    return trace


def arms(contact: bool = True) -> dict[str, list[Trace]]:
    return {
        "without": [synthetic_trace(1, contact), synthetic_trace(2, contact), synthetic_trace(3, contact, True)],
        "with": [synthetic_trace(4, contact), synthetic_trace(5, contact), synthetic_trace(6, contact)],
    }


def assert_pngs(paths, out_dir):
    assert [p.name for p in paths] == [f"{name}.png" for name in FIGURE_NAMES]
    assert len(paths) == 11
    for path in paths:
        assert path.parent == out_dir
        data = path.read_bytes()
        assert data.startswith(PNG_SIGNATURE), path.name
        assert len(data) > MIN_PNG_BYTES, path.name


def test_both_arms_write_all_eleven_pngs(tmp_path):
    out = tmp_path / "figs"
    assert_pngs(make_figures(arms(), CONFIG, out), out)


@pytest.mark.parametrize("arm", ["with", "without"])
def test_one_arm_writes_all_eleven_pngs(tmp_path, arm):
    assert_pngs(make_figures({arm: arms()[arm]}, CONFIG, tmp_path), tmp_path)


def test_no_contact_and_no_approaching_point_still_write_figures(tmp_path):
    assert_pngs(make_figures(arms(contact=False), CONFIG, tmp_path / "a"), tmp_path / "a")
    still = Trace.allocate(SAMPLES, 3, 1, 3)
    still.arrays["t"][:] = np.arange(SAMPLES) * CONFIG.simulation.dt
    assert_pngs(make_figures({"with": [still]}, CONFIG, tmp_path / "b"), tmp_path / "b")


def test_no_arm_is_an_error(tmp_path):
    with pytest.raises(ValueError):
        make_figures({}, CONFIG, tmp_path)


def _count(panel, index: int = 0) -> int:
    s = panel.series[index]
    return int(np.sum(np.isfinite(s.x) & np.isfinite(s.y)))


def test_figures_select_the_samples_their_captions_describe():
    data = arms()
    panels = _panels(data, CONFIG)
    with_ = data["with"]
    energy = np.concatenate([t.approach_energy[:, 0] for t in with_])
    excess = energy - np.concatenate([t.approach_energy_limit[:, 0] for t in with_])
    positive = excess > 0
    # 5a: every approaching sample of both arms; 5b: only those within the contact radius
    assert [s.label for s in panels["fig05a"].series] == ["Without constraints", "With constraints"]
    assert _count(panels["fig05a"], 1) == np.sum(~np.isnan(energy))
    distance = np.concatenate([t.approach_distance[:, 0] for t in with_])
    assert _count(panels["fig05b"], 1) == np.sum(distance <= CONFIG.human.radius)
    # 6: positive excesses after the first sample (no step before k = 0)
    first_row = np.zeros(len(excess), bool)
    first_row[::SAMPLES] = True
    assert _count(panels["fig06"]) == np.sum(positive & ~first_row)
    # 9: positive excesses whose previous torque was not clipped and that had a row at k-1
    clip = np.concatenate([np.linalg.norm(t.tau_qp - t.tau, axis=1) for t in with_])
    prev_clip = np.concatenate([[np.nan], clip[:-1]])
    prev_clip[first_row] = np.nan
    prev_jac = np.concatenate([[np.nan], np.concatenate([t.approach_jacobian_norm[:, 0] for t in with_])[:-1]])
    prev_jac[first_row] = np.nan
    expected9 = positive & (prev_clip == 0) & np.isfinite(prev_jac)
    assert _count(panels["fig09"]) == np.sum(expected9)
    assert panels["fig09"].guide_x == pytest.approx(0.03)
    # 11: also |J_ap| > 0.03 at k-1 and a defined link change
    assert _count(panels["fig11"]) == np.sum(expected9 & (prev_jac > 0.03))
    # 12: the degenerate scenario 2 of the 'without' arm is left out of both arms (3 links x 25 samples each)
    assert _count(panels["fig12"], 0) == 2 * 75
    assert _count(panels["fig12"], 1) == 2 * 75
    assert "2" in panels["fig12"].note
    # 13: first contacts are the first sample of each of the three links' episodes
    kept = with_[:2]
    forces = np.concatenate([t.contact_force[:, 0, :] for t in kept])
    first = np.concatenate([np.isnan(np.vstack([np.full((1, 3), np.nan), t.contact_force[:-1, 0, :]]))
                            for t in kept]) & ~np.isnan(forces)  # fmt: skip
    assert np.sum(first) == 2 * 3
    over = forces > CONFIG.limits.force_safe
    assert _count(panels["fig13"], 0) == np.sum(over)
    assert _count(panels["fig13"], 1) == np.sum(over & first)
    assert _count(panels["fig14"]) == np.sum(over & ~first)
