"""Watching one scenario of a run: a dashboard of its stored quantities and an animation of the robot.

    from safeqp_cli.show import write_animation, write_dashboard

    traces = {"without": trace_off, "with": trace_on}          # one scenario, one or both arms
    write_dashboard(traces, config, "scenario-007-dashboard.png", "run.h5, scenario 7", robot.torque_limit)
    write_animation(traces, scenario, config, robot, "scenario-007.gif", fps=20, speed=1.0)

The dashboard draws the stored arrays only (of the robot model, only its torque limits); the
animation uses the robot model for the forward kinematics of the stored joint positions. ``safeqp show`` calls both.
"""

from .animation import (
    VIDEO_FORMATS,
    PlaybackError,
    check_playback,
    check_robot,
    frame_samples,
    frame_times,
    mp4_available,
    recorded_duration,
    write_animation,
)
from .dashboard import dashboard_figure, over_limit, torque_saturation, write_dashboard

__all__ = [
    "VIDEO_FORMATS",
    "PlaybackError",
    "check_playback",
    "check_robot",
    "dashboard_figure",
    "frame_samples",
    "frame_times",
    "mp4_available",
    "over_limit",
    "recorded_duration",
    "torque_saturation",
    "write_animation",
    "write_dashboard",
]
