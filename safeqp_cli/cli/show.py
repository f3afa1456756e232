"""The show command: watch one scenario of a run."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..config import load_config

from .common import (
    app, ARM_CHOICES, _arms_asked, _check_choice, _check_output, _load_robot, _note, out, OverwriteOpt, _progress,
    _staged, UsageError, _user_errors,
)


SHOW_VIDEOS = ("gif", "mp4", "none")


def _index_ranges(indices: list[int]) -> str:
    """Sorted indices as runs: [0, 1, 2, 5] -> "0-2, 5"."""
    runs: list[list[int]] = []
    for i in sorted(indices):
        if runs and i == runs[-1][1] + 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs) or "none"


def _show_traces(run_path: Path, run, scenario: int, arm: str) -> dict:
    """{arm: trace} of ``scenario`` in the arms asked (``both``: those it is finished in).

    A scenario index out of range, an arm the file lacks or a scenario not finished in the arm asked is a
    usage error that names what the file holds.
    """
    asked = _arms_asked(run_path, run, arm)
    count = len(run.scenarios.scenarios)
    if not 0 <= scenario < count:
        raise UsageError(f"{run_path}: has no scenario {scenario}; its scenarios are 0-{count - 1} (groups s000 ...)")
    traces = {a: run.arms[a][run.indices[a].index(scenario)] for a in asked if scenario in run.indices[a]}
    missing = [a for a in asked if a not in traces]
    if missing and (arm != "both" or not traces):
        finished = "; ".join(f"arm {a!r}: {_index_ranges(run.indices[a])}" for a in asked)
        raise UsageError(f"{run_path}: scenario {scenario} is not finished in arm {', '.join(missing)} (an interrupted "
                         f"run); finished: {finished}")
    if missing:
        _note(f"scenario {scenario} is not finished in arm {missing[0]!r}; showing "
              f"{', '.join(traces)}")
    return traces


@app.command("show")
def show_cmd(
    run_path: Annotated[Path, typer.Argument(metavar="RUN.h5", help="run file from 'safeqp run'")],
    scenario: Annotated[int, typer.Option("--scenario", "-n", help="scenario index, 0-based as the run file's groups "
                                          "s000, s001, ...", show_default=False)],
    arm: Annotated[str, typer.Option("--arm", help="'with', 'without' or 'both' (the arms the file holds, overlaid "
                                     "in the dashboard and side by side in the animation)")] = "both",
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="folder for scenario-NNN-dashboard.png and "
                                          "scenario-NNN.gif / .mp4")] = Path("results/show"),
    speed: Annotated[float, typer.Option("--speed", help="playback speed: simulated seconds per second of video "
                                         "(1.0 = real time); at least fps * dt, so that no two frames show one "
                                         "sample")] = 1.0,
    fps: Annotated[int, typer.Option("--fps", help="video frames per second [1/s]; frame f shows the sample nearest "
                                     "to t = f * speed / fps [s]")] = 20,
    video: Annotated[str, typer.Option("--video", help="animation format: 'gif' (matplotlib and Pillow), 'mp4' (needs "
                                       "ffmpeg) or 'none' (the dashboard only)")] = "gif",
    config_path: Annotated[
        Optional[Path], typer.Option("--config", "-c", help="the study's YAML, whose robot (robot.urdf) draws the "
                                     "animation when the run file was made in another checkout or on another machine; "
                                     "the limits drawn stay the run's, the torque limits are the robot's "
                                     "[default: the run's config]")
    ] = None,
    overwrite: OverwriteOpt = False,
) -> None:
    """Watch one scenario of a run: a dashboard PNG of its stored quantities over time and an animation of the robot.

    The dashboard shows, from the stored traces only, the approaching point's distance to each obstacle
    [m], E_imp against E_lim(d) [J], the contact force per link against F_safe [N], the links approached
    and in contact, the joints whose torque saturated and the goal error [m], every sample over a limit
    marked. The animation draws the robot's wire (forward kinematics of the stored q), the obstacles,
    the approaching point coloured by E_imp / E_lim and each contact force as an arrow.
    """
    from ..show import PlaybackError, check_playback, check_robot, mp4_available, write_animation, write_dashboard
    from ..store import read_run

    with _user_errors():
        _check_choice("--arm", arm, ARM_CHOICES)
        _check_choice("--video", video, SHOW_VIDEOS)
        if video == "mp4" and not mp4_available():
            raise UsageError("--video mp4 needs ffmpeg, which matplotlib does not find (on PATH or at rcParams "
                             "animation.ffmpeg_path): install ffmpeg (e.g. apt-get install ffmpeg) or use --video gif")
        run = read_run(run_path)
        traces = _show_traces(run_path, run, scenario, arm)
        name = f"scenario-{scenario:03d}"
        outputs = [out_dir / f"{name}-dashboard.png"] + ([out_dir / f"{name}.{video}"] if video != "none" else [])
        # Without a video only the numbers themselves are checked (dt 0): no frame shows a sample twice then.
        try:
            check_playback(fps, speed, run.config.simulation.dt if video != "none" else 0.0)
        except PlaybackError as exc:
            raise UsageError(f"--fps {fps} --speed {speed:g}: {exc}") from None
        source = str(config_path) if config_path else f"{run_path}:/config"
        drawn = load_config(config_path) if config_path else run.config
        if _robot_key(drawn) != _robot_key(run.config):
            _note(f"{config_path}: its robot (robot.urdf {Path(drawn.robot.urdf).name}) "
                  f"is not the one {run_path} was simulated with ({Path(run.config.robot.urdf).name}, or other "
                  "robot keys): the animation shows the stored joint angles on it")
        robot = _load_robot(drawn, source, stored=config_path is None,
                            urdf=None if config_path else run.robot_urdf)
        try:
            check_robot(robot, traces)
        except ValueError as exc:
            raise UsageError(f"{source}: {exc}") from None
        for path in outputs:
            _check_output(path, overwrite)
        # Each output is written in full or not at all: an animation interrupted half-way leaves no file.
        with _staged(out_dir) as stage:
            write_dashboard(traces, run.config, stage / outputs[0].name, f"{run_path.name}, scenario {scenario}",
                            robot.torque_limit)
        out.print(f"dashboard: {outputs[0]}")
        if video != "none":
            started = time.perf_counter()
            with _progress() as progress, _staged(out_dir) as stage:
                task = progress.add_task("frames", total=None, info="")
                frames = write_animation(traces, run.scenarios.scenarios[scenario], run.config, robot,
                                         stage / outputs[1].name, fps=fps, speed=speed, video=video,
                                         on_frame=lambda done, total: progress.update(task, completed=done,
                                                                                      total=total))
            out.print(f"animation: {outputs[1]} ({frames} frames at {fps} fps, speed {speed:g}, "
                      f"{outputs[1].stat().st_size / 1e6:.2f} MB, {time.perf_counter() - started:.1f} s)")


def _robot_key(config) -> dict:
    """The robot section with the URDF by its file name: a checkout moved elsewhere draws the same robot."""
    robot = config.robot.model_dump(mode="json")
    return {**robot, "urdf": Path(str(robot["urdf"])).name}
