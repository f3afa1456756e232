"""The animation of one scenario: the robot, the obstacles, the approaching point and the contact forces.

``write_animation(traces, scenario, config, robot, path)`` draws each arm in a 3D view of its own,
side by side with the same fixed limits, and writes an animated GIF (matplotlib's PillowWriter) or an
MP4 (FFMpegWriter, needs ffmpeg). Frame f shows the simulation time t_f = f speed / fps [s] through
the recorded sample nearest to it: ``frame_times`` and ``frame_samples``.

What a frame draws, all in world coordinates [m]: the wire p_1..p_{N+1} (``robot.wire_points`` of
the stored q; link i is p_i -> p_{i+1}) with its joints, each link of radius r > 0 around it as a
translucent line 2 r wide with round ends (the outline of its capsule, to scale along the view's most
screen-parallel world axis), each obstacle with a sphere of the contact radius r_phi (to scale), the
goal, the stored end-effector path up to the frame, the approaching point (on link ``approach_link`` at
``approach_s``, ``geometry.points_at``, moved by r toward the obstacle onto a capsule's surface) coloured
by E_imp / E_lim, and the contact force of each link in contact as an arrow from the link's point
closest to the obstacle (``geometry.closest_points``, on the surface likewise) toward it, of length
proportional to F. The robot model serves the forward kinematics and the radii only; every other
number is the stored one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d import proj3d

from ..analysis.samples import recorded
from ..analysis.tables import ARM_TITLES, arms_present
from ..config import Config
from ..geometry import ZERO_DISTANCE, closest_points, points_at
from ..obstacles import ObstacleSet, obstacle_set, part_table
from ..robot import RobotModel, wire_points
from ..scenario import Scenario
from ..trace import Trace

VIDEO_FORMATS = ("gif", "mp4")
DEFAULT_FPS = 20.0  # [frames/s]
VIEW_SIZE = 5.0  # [in] per arm
COLORBAR_SPACE = 1.3  # [in] right of the views
ANIMATION_DPI = 80
#: Colours of E_imp / E_lim at the approaching point: green to gold up to the limit, red beyond it.
RATIO_NORM = Normalize(0.0, 2.0)
RATIO_CMAP = LinearSegmentedColormap.from_list(
    "safeqp_energy_ratio", [(0.0, "tab:green"), (0.499, "gold"), (0.5, "tab:red"), (1.0, "darkred")]
).with_extremes(over="darkred")
#: Length of a force arrow of F_safe, as a share of the views' side, unless the largest force
#: would then be longer than MAX_ARROW of it: the arrows then scale down together.
ARROW_AT_SAFE = 0.1
MAX_ARROW = 0.35
#: Frames a duration may fall short of a whole number of frame periods and still count its last
#: frame: t = k dt and duration fps / speed are rounded in floating point (0.7 * 3 / 0.3 = 6.999...).
FRAME_ROUNDING = 1e-9
#: Margin around every point drawn, as a share of the largest extent (fixed limits of the 3D views).
VIEW_MARGIN = 0.08
TICKS = 5  # at most, per axis: tick labels are most of a frame's drawing time


class PlaybackError(ValueError):
    """fps or speed cannot give one frame per distinct sample; the message says which value works."""


def check_playback(fps: float, speed: float, dt: float) -> None:
    """Raise PlaybackError unless fps > 0, speed is finite and > 0, and speed >= fps dt (no two frames on one
    sample)."""
    if not fps > 0:
        raise PlaybackError(f"fps must be > 0 frames per second, not {fps:g}")
    if not (speed > 0 and math.isfinite(speed)):
        raise PlaybackError(f"speed must be a finite number > 0 (1 = real time), not {speed:g}")
    smallest = fps * dt
    if speed < smallest * (1.0 - FRAME_ROUNDING):
        raise PlaybackError(f"speed {speed:g} at {fps:g} fps would show samples (dt = {dt:g} s) in two frames; "
                            f"the smallest speed is fps * dt = {smallest:g}")


def frame_times(duration: float, fps: float, speed: float) -> np.ndarray:
    """Simulation time of every frame, t_f = f speed / fps [s] for f = 0 .. floor(duration fps / speed)."""
    frames = math.floor(duration * fps / speed + FRAME_ROUNDING) + 1
    return np.arange(frames) * speed / fps


def frame_samples(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the recorded sample (finite ``t`` [s]) nearest to each time; the last one past its end."""
    valid = t[np.isfinite(t)]  # a diverged trace is recorded up to its divergence, NaN after
    if len(valid) < 2:
        return np.zeros(len(times), dtype=int)
    right = np.clip(np.searchsorted(valid, times), 1, len(valid) - 1)
    return np.where(times - valid[right - 1] <= valid[right] - times, right - 1, right)


def recorded_duration(traces: Mapping[str, Trace]) -> float:
    """Simulated time [s] from the first sample to the last recorded one of the longest trace."""
    return max(float(tr.arrays["t"][recorded(tr)][-1] - tr.arrays["t"][0]) for tr in traces.values())


@dataclass
class Poses:
    """What the frames of one arm draw, world [m]; F frames, P wire points, K obstacles, C contacts.

    Attributes:
        samples: trace sample shown in each frame, (F,).
        points: wire points, (F, P, 3).
        approach: approaching point of each obstacle, NaN without one, (F, K, 3).
        spheres: centre of each of the human's K spheres (``obstacles.obstacle_set``), (F, K, 3).
        ratio: E_imp / E_lim there, (F, K).
        contacts: per frame, (contact points (C, 3), forces (C, 3) [N] = F u, u the unit vector toward the obstacle).
    """

    samples: np.ndarray
    points: np.ndarray
    approach: np.ndarray
    ratio: np.ndarray
    contacts: list[tuple[np.ndarray, np.ndarray]]
    spheres: np.ndarray


def arm_poses(robot: RobotModel, trace: Trace, humans: ObstacleSet, samples: np.ndarray) -> Poses:
    """The forward kinematics of the stored q at ``samples``, where the human's spheres are then, and what
    stands on the wire."""
    a, data = trace.arrays, robot.create_data()
    k_obst = humans.count
    points = np.array([wire_points(robot, data, a["q"][k]) for k in samples])
    spheres = np.array([humans.at(float(a["t"][k])).centers for k in samples]).reshape(len(samples), k_obst, 3)
    approach, contacts = np.full((len(samples), k_obst, 3), np.nan), []
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = a["approach_energy"][samples] / a["approach_energy_limit"][samples]
    for f, k in enumerate(samples):
        obstacles = spheres[f]
        for j in np.nonzero(np.isfinite(a["approach_link"][k]))[0]:
            link = int(a["approach_link"][k, j]) - 1
            axis = points_at(points[f, link:link + 2], a["approach_s"][k, j : j + 1])[0]
            approach[f, j] = _facing(axis, obstacles[j], robot.radii[link])[0]
        starts, forces = [], []
        for j, link in zip(*np.nonzero(np.isfinite(a["contact_force"][k]))):
            start, toward = _facing(points_at(points[f], closest_points(points[f], obstacles[j])[0])[link],
                                    obstacles[j], robot.radii[link])
            if toward is not None:  # a point at the obstacle's centre has no direction toward it
                starts.append(start)
                forces.append(toward * a["contact_force"][k, j, link])
        contacts.append((np.reshape(starts, (-1, 3)), np.reshape(forces, (-1, 3))))
    return Poses(samples, points, approach, ratio, contacts, spheres)


def _facing(axis_point: np.ndarray, obstacle: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray | None]:
    """The surface point p + r u of a link of ``radius`` [m] facing ``obstacle`` from its axis point p, and the
    unit u = (o - p) / |o - p| (None when p is at the obstacle's centre: p itself is then returned)."""
    gap = obstacle - axis_point
    norm = np.linalg.norm(gap)
    if not norm > ZERO_DISTANCE:
        return axis_point, None
    toward = gap / norm
    return (axis_point + radius * toward if radius > 0 else axis_point), toward


def arrow_scale(traces: Mapping[str, Trace], force_safe: float, side: float) -> float:
    """Arrow length per newton [m/N] in views of ``side`` [m]: an arrow of F_safe [N] is ARROW_AT_SAFE of
    the side, or less if the largest stored |F| would then be longer than MAX_ARROW of it."""
    forces = [np.abs(tr.arrays["contact_force"][np.isfinite(tr.arrays["contact_force"])]) for tr in traces.values()]
    largest = max((float(f.max()) for f in forces if f.size), default=0.0)
    return side * min(ARROW_AT_SAFE / force_safe, MAX_ARROW / largest if largest > 0 else math.inf)


#: Line width of the wire [pt], and the opacity of the capsules drawn around it.
WIRE_WIDTH = 2.5
CAPSULE_ALPHA = 0.3


def points_per_metre(ax) -> float:
    """Display length [pt] of 1 m along the world axis that the view of ``ax`` (limits and view angles
    set) shows least foreshortened: the scale of a capsule's width. The other axes appear shorter (by up
    to 1 - cos of the elevation for z), so a capsule across the view is drawn a little too wide."""
    centre = np.array([np.mean(lim) for lim in (ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d())])
    half = float(np.diff(ax.get_xlim3d())[0]) / 2
    ends = np.vstack([centre, centre + half * np.eye(3)])
    x, y, _ = proj3d.proj_transform(*ends.T, ax.get_proj())
    pixels = ax.transData.transform(np.column_stack([x, y]))
    longest = float(np.linalg.norm(pixels[1:] - pixels[0], axis=1).max())
    return longest / half * 72.0 / ax.figure.dpi


class _Wire:
    """The robot drawn as its wire: a polyline through the link end points with a marker at each, and
    around each link of radius r > 0 a translucent line of width 2 r (``scale`` [pt/m]) with round ends."""

    def __init__(self, ax, color: str, radii: tuple[float, ...] = (), scale: float = 0.0):
        (self.line,) = ax.plot([], [], [], color=color, lw=WIRE_WIDTH, marker="o", ms=4, mfc="white", zorder=3)
        self.capsules = [(i, ax.plot([], [], [], color=color, lw=2.0 * r * scale, alpha=CAPSULE_ALPHA,
                                     solid_capstyle="round", zorder=2)[0]) for i, r in enumerate(radii) if r > 0]

    def update(self, points: np.ndarray) -> None:
        self.line.set_data_3d(points[:, 0], points[:, 1], points[:, 2])
        for i, line in self.capsules:
            line.set_data_3d(points[i:i + 2, 0], points[i:i + 2, 1], points[i:i + 2, 2])


def _sphere(ax, centre: np.ndarray, radius: float):
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 13), np.linspace(0, np.pi, 7))
    return ax.plot_wireframe(centre[0] + radius * np.cos(u) * np.sin(v), centre[1] + radius * np.sin(u) * np.sin(v),
                             centre[2] + radius * np.cos(v), color="tab:red", lw=0.5, alpha=0.6)


class _ArmView:
    """One arm's 3D axes and the artists that each frame updates (none is re-created but the arrows)."""

    def __init__(self, ax, arm: str, trace: Trace, poses: Poses, scenario: Scenario, config: Config, scale: float,
                 radii: tuple[float, ...], humans: ObstacleSet):
        self.ax, self.arm, self.trace, self.poses, self.scale = ax, arm, trace, poses, scale
        self.wire = _Wire(ax, "0.25", radii, points_per_metre(ax) if any(r > 0 for r in radii) else 0.0)
        (self.path,) = ax.plot([], [], [], color="tab:purple", lw=1.0, alpha=0.4)
        # Each sphere of the human with its contact zone r_phi (the paper's point: the zone alone); a moving
        # human is drawn anew each frame.
        self.sizes = [r + config.human.radius for r in (humans.at(0.0).radii or (0.0,) * humans.count)]
        self.moving, self.bodies = humans.moving, []
        self._draw_human(0)
        ax.plot(*scenario.goal[:, None], ls="none", marker="*", ms=12, color="tab:green")
        self.approach = [ax.plot([], [], [], ls="none", marker="o", ms=9, mec="black", zorder=5)[0]
                         for _ in range(humans.count)]
        self.arrows = None
        self.stamp = ax.text2D(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=9, family="monospace")
        self.ee, self.last = trace.arrays["ee"], int(np.nonzero(recorded(trace))[0][-1])

    def _draw_human(self, f: int) -> None:
        for artist in self.bodies:
            artist.remove()
        self.bodies = []
        for o, size in zip(self.poses.spheres[f], self.sizes):
            # The centre inside the approach ring, the surface (and contact zone) as a wireframe.
            self.bodies += [*self.ax.plot(*o[:, None], ls="none", marker="o", ms=5, color="tab:red", zorder=6),
                            _sphere(self.ax, o, size)]

    def update(self, f: int) -> None:
        p, k = self.poses, int(self.poses.samples[f])
        if self.moving:
            self._draw_human(f)
        self.wire.update(p.points[f])
        self.path.set_data_3d(self.ee[: k + 1, 0], self.ee[: k + 1, 1], self.ee[: k + 1, 2])
        for j, marker in enumerate(self.approach):
            point = p.approach[f, j]
            marker.set_data_3d(point[:1], point[1:2], point[2:])
            marker.set_markerfacecolor(RATIO_CMAP(RATIO_NORM(p.ratio[f, j])) if np.isfinite(p.ratio[f, j]) else "none")
        if self.arrows is not None:
            self.arrows.remove()
            self.arrows = None
        starts, forces = p.contacts[f]
        if len(starts):  # a 3D quiver cannot be moved: the few arrows are drawn anew
            self.arrows = self.ax.quiver(*starts.T, *(forces * self.scale).T, color="tab:blue", lw=2.0,
                                         arrow_length_ratio=0.25, zorder=7)
        end = " (end)" if k == self.last and self.trace.status != "completed" else ""
        self.stamp.set_text(f"{ARM_TITLES[self.arm]}\nt = {self.trace.arrays['t'][k]:.3f} s, sample {k}{end}")


def _limits(poses: list[Poses], scenario: Scenario, traces: list[Trace],
            radius: float = 0.0) -> tuple[np.ndarray, float]:
    """Centre (3,) and half-width [m] of the one cube holding every point any frame draws, and the capsules
    of the largest link ``radius`` [m] around the link end points."""
    ee = [tr.arrays["ee"][recorded(tr)] for tr in traces]
    pts = np.vstack([p.points.reshape(-1, 3) for p in poses] + ee + [p.spheres.reshape(-1, 3) for p in poses]
                    + [scenario.goal[None]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return (lo + hi) / 2, (1 + VIEW_MARGIN) * (float((hi - lo).max()) / 2 + radius)


def mp4_available() -> bool:
    """Whether matplotlib finds ffmpeg (on PATH, or rcParams["animation.ffmpeg_path"]) to write MP4."""
    return animation.FFMpegWriter.isAvailable()


def _writer(video: str, fps: float):
    if video == "gif":
        return animation.PillowWriter(fps=fps)
    if video == "mp4":
        if not mp4_available():
            raise RuntimeError("MP4 needs ffmpeg, which matplotlib does not find")
        return animation.FFMpegWriter(fps=fps)
    raise ValueError(f"video must be one of {', '.join(VIDEO_FORMATS)}, not {video!r}")


def check_robot(robot: RobotModel, traces: Mapping[str, Trace]) -> None:
    """Raise ValueError unless the robot has the traces' joints and links (its q drives the wire)."""
    for arm, tr in traces.items():
        joints, links = tr.arrays["q"].shape[1], tr.arrays["contact_force"].shape[2]
        if (robot.nv, robot.n_links) != (joints, links):
            raise ValueError(f"the robot has {robot.nv} joints and {robot.n_links} links, the {arm!r} trace "
                             f"{joints} joints and {links} links: not the robot of this run")


def write_animation(traces: Mapping[str, Trace], scenario: Scenario, config: Config, robot: RobotModel,
                    path: str | Path, fps: float = DEFAULT_FPS, speed: float = 1.0, video: str = "gif",
                    dpi: float = ANIMATION_DPI, on_frame: Callable[[int, int], None] | None = None) -> int:
    """Write the animation of ``scenario`` in each arm of ``traces`` to ``path``; returns the frame count.

    ``on_frame(done, total)`` is called after each frame is written (a progress bar).

    ``fps`` [frames/s] and ``speed`` (simulated seconds per second of playback) give the frames
    (``frame_times``); ``video`` is "gif" or "mp4". Raises PlaybackError for an fps or speed that
    ``check_playback`` refuses, ValueError for a robot not of these traces, RuntimeError for an MP4
    without ffmpeg.
    """
    arms = {arm: traces[arm] for arm in arms_present({arm: [t] for arm, t in traces.items()})}
    check_playback(fps, speed, config.simulation.dt)
    check_robot(robot, arms)
    writer = _writer(video, fps)
    times = frame_times(recorded_duration(arms), fps, speed)
    humans = obstacle_set(config, scenario)
    poses = {arm: arm_poses(robot, tr, humans, frame_samples(tr.arrays["t"], times)) for arm, tr in arms.items()}
    fig, views = _figure(arms, poses, scenario, config, dpi, robot.radii, humans)
    with writer.saving(fig, str(path), dpi):
        for f in range(len(times)):
            for view in views:
                view.update(f)
            writer.grab_frame()
            if on_frame is not None:
                on_frame(f + 1, len(times))
    return len(times)


def _figure(arms: Mapping[str, Trace], poses: Mapping[str, Poses], scenario: Scenario, config: Config,
            dpi: float, radii: tuple[float, ...], humans: ObstacleSet) -> tuple[Figure, list[_ArmView]]:
    """The figure of the animation, one 3D view per arm with the same limits, and the views' artists;
    ``radii`` [m] are the links' (the wire's when all are 0)."""
    fig = Figure(figsize=(VIEW_SIZE * len(arms) + COLORBAR_SPACE, VIEW_SIZE + 0.6), dpi=dpi)
    FigureCanvasAgg(fig)
    centre, half = _limits(list(poses.values()), scenario, list(arms.values()), max(radii, default=0.0))
    scale = arrow_scale(arms, float(part_table(config).force_safe.min()), 2 * half)
    width = (1.0 - COLORBAR_SPACE / fig.get_figwidth()) / len(arms)
    views = []
    for i, (arm, tr) in enumerate(arms.items()):
        ax = fig.add_axes((i * width, 0.1, width, 0.9), projection="3d")
        for setter, axis, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), (ax.xaxis, ax.yaxis, ax.zaxis), centre):
            setter(c - half, c + half)
            axis.set_major_locator(MaxNLocator(TICKS))
        ax.set_box_aspect((1, 1, 1))
        ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
        ax.tick_params(labelsize=7, pad=0)
        views.append(_ArmView(ax, arm, tr, poses[arm], scenario, config, scale, radii, humans))
    cax = fig.add_axes((1.0 - 0.9 / fig.get_figwidth(), 0.2, 0.15 / fig.get_figwidth(), 0.6))
    fig.colorbar(ScalarMappable(RATIO_NORM, RATIO_CMAP), cax=cax, extend="max").set_label(
        "$E_\\mathrm{imp} / E_\\mathrm{lim}$ at the approaching point", fontsize=8)
    f_safe = config.limits.force_safe
    keys = [Line2D([], [], color="0.25", lw=WIRE_WIDTH, marker="o", mfc="white", label="robot wire"),
            *([Line2D([], [], color="0.25", lw=8, alpha=CAPSULE_ALPHA, solid_capstyle="round",
                      label="capsule links (radius to scale)")] if any(r > 0 for r in radii) else []),
            Line2D([], [], ls="none", marker="o", color="tab:red",
                   label=f"obstacle, $r_\\phi$ = {config.human.radius:g} m"),
            Line2D([], [], ls="none", marker="o", ms=8, mec="black", mfc="gold", label="approaching point"),
            Line2D([], [], ls="none", marker="*", ms=10, color="tab:green", label="goal"),
            Line2D([], [], color="tab:purple", alpha=0.4, label="end-effector path"),
            Line2D([], [], color="tab:blue", lw=2,
                   label=f"contact force (F_safe = {f_safe:g} N: {f_safe * scale:.2g} m)")]
    fig.legend(handles=keys, loc="lower center", ncols=len(keys), fontsize=7, frameon=False)
    return fig, views
