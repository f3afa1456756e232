"""The scenario animation: frame times and samples, what a frame draws, and GIF / MP4 files of the frames asked for."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from safeqp_cli import Scenario, Trace
from safeqp_cli.obstacles import obstacle_set
from safeqp_cli.robot import wire_points
from safeqp_cli.show.animation import (
    ARROW_AT_SAFE,
    MAX_ARROW,
    PlaybackError,
    arm_poses,
    arrow_scale,
    check_playback,
    check_robot,
    frame_samples,
    frame_times,
    mp4_available,
    recorded_duration,
    write_animation,
)

from show_helpers import CONFIG, CONTACTS, OBSTACLES, synthetic_scenario, synthetic_trace

DT = CONFIG.simulation.dt
#: Dots per inch of the animations written here: small, so that the tests stay fast.
TEST_DPI = 30
#: Positions computed two ways (wire points of Pinocchio, then interpolated) agree to rounding [m].
POSITION_ATOL = 1e-12


def _expected_frames(t: np.ndarray, fps: float, speed: float) -> int:
    """floor(duration fps / speed) + 1 from a stored time axis; rounded first so that 5.9999999 counts as 6."""
    duration = t[np.isfinite(t)][-1] - t[0]
    return math.floor(round(duration * fps / speed, 6)) + 1


def test_frame_times_are_f_speed_over_fps_up_to_the_duration():
    assert len(frame_times(5.0, 20, 1.0)) == 101  # a paper scenario at the defaults
    times = frame_times(0.3, 5, 0.25)
    assert len(times) == 7 and np.allclose(times, np.arange(7) * 0.05, rtol=0, atol=1e-15)
    assert 0.7 * 3 / 0.3 < 7 and len(frame_times(0.7, 3, 0.3)) == 8  # 6.999... in floating point: the last frame counts
    assert len(frame_times(0.3, 5, 2.0)) == 1
    assert len(frame_times(0.31, 10, 0.1)) == 32


def test_frame_samples_are_the_nearest_recorded_samples():
    t = np.arange(11) * DT
    assert frame_samples(t, np.array([0.0, 0.0009, 0.0011, 0.0199, 0.02, 0.5])).tolist() == [0, 0, 1, 10, 10, 10]
    t[6:] = np.nan  # diverged after sample 5: frames past its end show it
    assert frame_samples(t, np.array([0.0031, 0.0096, 0.02])).tolist() == [2, 5, 5]


def test_check_playback_refuses_a_speed_that_shows_a_sample_twice():
    check_playback(20, 0.04, DT)  # exactly one sample per frame
    with pytest.raises(PlaybackError, match=r"the smallest speed is fps \* dt = 0.04"):
        check_playback(20, 0.039, DT)
    for speed in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(PlaybackError, match="speed must be a finite number > 0"):
            check_playback(20, speed, DT)
    with pytest.raises(PlaybackError, match="fps must be > 0"):
        check_playback(-1, 1.0, DT)


def test_poses_put_the_approaching_point_and_the_force_arrows_on_the_wire(robot):
    trace = synthetic_trace(1)
    a, data = trace.arrays, robot.create_data()
    j, link, start, _ = CONTACTS[0]
    samples = np.array([0, start, start + 1, 99])
    poses = arm_poses(robot, trace, obstacle_set(CONFIG, synthetic_scenario()), samples)
    for f, k in enumerate(samples):
        points = wire_points(robot, data, a["q"][k])
        assert np.array_equal(poses.points[f], points)
        for o in range(len(OBSTACLES)):
            if np.isnan(a["approach_link"][k, o]):
                assert np.isnan(poses.approach[f, o]).all()
                continue
            i, s = int(a["approach_link"][k, o]) - 1, a["approach_s"][k, o]
            assert np.allclose(poses.approach[f, o], points[i] + s * (points[i + 1] - points[i]), rtol=0,
                               atol=POSITION_ATOL)
            assert poses.ratio[f, o] == a["approach_energy"][k, o] / a["approach_energy_limit"][k, o]
    assert [len(c[0]) for c in poses.contacts] == [0, 1, 1, 0]
    contact, force = poses.contacts[1]
    points = wire_points(robot, data, a["q"][start])
    gap = OBSTACLES[j] - contact[0]
    assert np.isclose(np.linalg.norm(force[0]), abs(a["contact_force"][start, j, link]), rtol=1e-12)
    assert np.isclose(force[0] @ gap, np.linalg.norm(force[0]) * np.linalg.norm(gap), rtol=1e-9)  # toward it
    edge = points[link + 1] - points[link]  # the contact point is on the link in contact
    assert np.isclose(np.linalg.norm(np.cross(contact[0] - points[link], edge)), 0.0, atol=1e-12)


def test_arrow_scale_draws_f_safe_at_its_share_of_the_view_unless_a_force_is_too_long():
    calm, strong = synthetic_trace(1), synthetic_trace(2)
    calm.arrays["contact_force"][:] = np.nan
    assert arrow_scale({"with": calm}, 150.0, 2.0) == ARROW_AT_SAFE * 2.0 / 150.0
    strong.arrays["contact_force"][40, 0, 2] = -6000.0
    assert arrow_scale({"without": calm, "with": strong}, 150.0, 2.0) == MAX_ARROW * 2.0 / 6000.0


@pytest.mark.parametrize(("fps", "speed"), [(5, 0.1), (10, 0.2)])
def test_gif_has_exactly_the_frames_asked_for(tmp_path, robot, fps, speed):
    traces = {"without": synthetic_trace(1), "with": synthetic_trace(2, diverged_at=60)}
    path = tmp_path / "s.gif"
    frames = write_animation(traces, synthetic_scenario(), CONFIG, robot, path, fps=fps, speed=speed, dpi=TEST_DPI)
    expected = _expected_frames(traces["without"].arrays["t"], fps, speed)
    assert frames == expected and expected > 5
    with Image.open(path) as gif:
        assert gif.n_frames == expected  # Pillow merges identical frames: each frame's time stamp differs
        assert gif.info["duration"] == 1000 / fps  # [ms] per frame: real time at speed 1


def test_one_arm_and_a_diverged_trace_end_at_its_last_recorded_sample(tmp_path, robot):
    trace = synthetic_trace(3, diverged_at=51)
    assert recorded_duration({"with": trace}) == trace.arrays["t"][50]
    frames = write_animation({"with": trace}, synthetic_scenario(), CONFIG, robot, tmp_path / "d.gif", fps=10,
                             speed=0.1, dpi=TEST_DPI)
    with Image.open(tmp_path / "d.gif") as gif:
        assert frames == gif.n_frames == _expected_frames(trace.arrays["t"], 10, 0.1) == 11


def test_refuses_a_robot_of_other_joints_and_a_speed_too_small(tmp_path, robot):
    small = Trace.allocate(11, 3, 1, 2)
    with pytest.raises(ValueError, match="6 joints and 6 links, the 'with' trace 3 joints and 2 links"):
        check_robot(robot, {"with": small})
    with pytest.raises(PlaybackError, match="smallest speed"):
        write_animation({"with": synthetic_trace(1)}, synthetic_scenario(), CONFIG, robot, tmp_path / "x.gif",
                        fps=20, speed=0.01)
    assert not (tmp_path / "x.gif").exists()


@pytest.mark.skipif(not mp4_available(), reason="ffmpeg is not installed")
def test_mp4_is_written_with_ffmpeg(tmp_path, robot):
    path = tmp_path / "s.mp4"
    frames = write_animation({"with": synthetic_trace(1)}, synthetic_scenario(), CONFIG, robot, path, fps=5,
                             speed=0.1, video="mp4", dpi=TEST_DPI)
    assert frames == _expected_frames(synthetic_trace(1).arrays["t"], 5, 0.1)
    assert path.read_bytes()[4:8] == b"ftyp"  # an ISO media (MP4) file


def test_capsule_links_are_drawn_to_scale_and_their_points_on_the_surface(capsule_robot):
    """A link of radius r > 0 is drawn as a line 2 r wide (points_per_metre of the view) around the wire, a wire
    link is not; the approaching point and the contact arrows' starts lie on the surfaces, r from the axis toward
    the obstacle."""
    from safeqp_cli.geometry import nearest_on_segment
    from safeqp_cli.show.animation import _figure, points_per_metre

    trace = synthetic_trace(1)
    a, data = trace.arrays, capsule_robot.create_data()
    samples = np.array([0, CONTACTS[0][2]])
    poses = arm_poses(capsule_robot, trace, obstacle_set(CONFIG, synthetic_scenario()), samples)
    for f, k in enumerate(samples):
        points = wire_points(capsule_robot, data, a["q"][k])
        for o in np.flatnonzero(np.isfinite(a["approach_link"][k])):
            i, s = int(a["approach_link"][k, o]) - 1, a["approach_s"][k, o]
            axis = points[i] + s * (points[i + 1] - points[i])
            toward = (OBSTACLES[o] - axis) / np.linalg.norm(OBSTACLES[o] - axis)
            np.testing.assert_allclose(poses.approach[f, o], axis + capsule_robot.radii[i] * toward, rtol=0,
                                       atol=POSITION_ATOL)
    (start,), _ = poses.contacts[1]
    link = CONTACTS[0][1]
    axis_distance = nearest_on_segment(points[link].tolist(), points[link + 1].tolist(), start.tolist(), 0.0, 1.0)[1]
    assert axis_distance == pytest.approx(capsule_robot.radii[link], abs=POSITION_ATOL)
    fig, views = _figure({"with": trace}, {"with": poses}, synthetic_scenario(), CONFIG, TEST_DPI, capsule_robot.radii,
                         obstacle_set(CONFIG, synthetic_scenario()))
    views[0].update(0)
    drawn = dict(views[0].wire.capsules)
    scale = points_per_metre(views[0].ax)
    assert set(drawn) == {i for i, r in enumerate(capsule_robot.radii) if r > 0}
    for i, line in drawn.items():
        assert line.get_linewidth() == pytest.approx(2 * capsule_robot.radii[i] * scale, rel=1e-12)
        np.testing.assert_array_equal(np.array(line.get_data_3d()).T, poses.points[0][i : i + 2])


def test_a_moving_human_is_drawn_where_its_path_has_it(robot, tmp_path):
    """A scenario whose obstacles walk: each frame's spheres are the obstacle set at the frame's sample time, and
    the animation of such a scenario is written with one frame per time asked for."""
    trace = synthetic_trace(1)
    paths = np.array([[[0.0, 0.6, 0.3, 0.5], [0.2, 0.4, 0.3, 0.5]], [[0.0, -0.3, 0.5, 0.8], [0.1, -0.3, 0.6, 0.8]]])
    scenario = Scenario(synthetic_scenario().q0, synthetic_scenario().goal, OBSTACLES, paths)
    humans = obstacle_set(CONFIG, scenario)
    samples = np.array([0, 25, 50, 99])
    poses = arm_poses(robot, trace, humans, samples)
    for f, k in enumerate(samples):
        assert np.array_equal(poses.spheres[f], humans.at(float(trace.arrays["t"][k])).centers)
    assert not np.array_equal(poses.spheres[0], poses.spheres[-1])
    frames = write_animation({"with": trace}, scenario, CONFIG, robot, tmp_path / "walk.gif", fps=10, speed=0.5,
                             dpi=TEST_DPI)
    with Image.open(tmp_path / "walk.gif") as gif:
        assert gif.n_frames == frames
