"""The commands that simulate: find-scenarios and run."""

from __future__ import annotations

import math

import time
from pathlib import Path
from typing import Annotated, Optional

import typer

from ..config import ConfigError, load_config, with_overrides, with_scenarios_of
from ..interrupts import interruptible

from .common import (
    app, _check_folder, _check_output, _check_writable, console, _executor, ExecutorOpt, _load_robot, _note, out,
    OverwriteOpt, _progress, SchedulerOpt, _space_errors, UsageError, _user_errors, WorkersOpt,
)


@app.command("find-scenarios")
def find_scenarios_cmd(
    config_path: Annotated[Path, typer.Argument(metavar="CONFIG", help="YAML config (keys override the paper's "
                                                "defaults)")],
    out_path: Annotated[
        Path, typer.Option("--out", "-o", help="scenarios file to write")
    ] = Path("results/scenarios.h5"),
    seed: Annotated[Optional[int], typer.Option(help="override scenarios.seed")] = None,
    count: Annotated[Optional[int], typer.Option(help="override scenarios.count")] = None,
    workers: WorkersOpt = None,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    resume: Annotated[bool, typer.Option("--resume", help="continue an interrupted search in --out")] = False,
    overwrite: OverwriteOpt = False,
) -> None:
    """Find randomized scenarios whose free motion reaches its goal, and place obstacles on each path.

    Goals and starts are drawn at random; each try is simulated for the configured duration without
    obstacles and kept if the end-effector settles on the goal (docs/method.md, Scenario search). Its
    scenarios.obstacles obstacles (default 1) are then put on the robot's wire at random samples, links and
    positions, each at a sample of its own and on a link of its own while obstacle_links has one left. Scenarios listed
    under scenarios.explicit are stored as given instead. The same seed and config give the same
    scenarios, with any --workers.
    """
    from ..scenarios import check_scenarios, explicit_scenarios, search_scenarios
    from ..store import read_scenarios, stored_urdf, write_scenarios

    with _user_errors():
        config = load_config(config_path)
        _note_no_key(config_path)
        for option, key, value in (("--seed", "seed", seed), ("--count", "count", count)):
            if value is None:
                continue
            if key == "count" and config.scenarios.explicit:
                raise UsageError(f"{config_path}: --count does not apply to scenarios.explicit (all are stored)")
            try:
                config = with_overrides(config, "scenarios", **{key: value})
            except ConfigError as exc:
                raise UsageError(f"{option} {value}: {exc}") from None
        previous = None
        if resume and out_path.exists():
            previous, stored, _ = read_scenarios(out_path)
            if stored.to_yaml() != config.to_yaml():
                raise UsageError(f"{out_path}: a search with another config; --resume needs the same config and "
                                 "options")
            if previous.complete:
                out.print(f"{out_path}: the search is already complete ({previous.accepted} scenarios)")
                return
        else:
            _check_output(out_path, overwrite, make_folder=False)  # made once the config and robot are checked
        robot = _load_robot(config, str(config_path))  # report a bad URDF before any work
        if previous is not None and stored_urdf(out_path) not in (None, robot.urdf):
            raise UsageError(f"{out_path}: a search with another robot URDF text than {config.robot.urdf}'s now "
                             "(edited since?); --resume needs the same robot")
        sc = config.scenarios
        if not sc.explicit and sc.obstacle_links[1] > robot.n_links:
            raise UsageError(f"{config_path}: scenarios.obstacle_links {list(sc.obstacle_links)} goes past the "
                             f"robot's {robot.n_links} links (robot.points)")
        last_test = config.simulation.duration - (sc.success_samples - 1) * config.simulation.dt
        if not sc.explicit and last_test < config.controller.approach_time:
            # The spring end reaches the goal at T* only; before it, it pulls the end point short of the goal.
            _note(f"{config_path}: the success test starts at {last_test:g} s, before the "
                  f"spring end reaches the goal (controller.approach_time {config.controller.approach_time:g} "
                  "s): a try passes only within scenarios.success_tolerance of the goal before the end point "
                  "can arrive; lengthen simulation.duration, or list scenarios under scenarios.explicit")
        # The workers and the scheduler are checked before the --out folder is made.
        jobs = None if sc.explicit else _executor(executor, workers, scheduler)
        _check_folder(out_path.parent)
        started = time.perf_counter()
        kept = "what it held before" if sc.explicit else "the search up to its last checkpoint (marked incomplete)"
        with _space_errors(out_path, kept, resume=not sc.explicit):
            if sc.explicit:
                sset = explicit_scenarios(config)
                check_scenarios(sset.scenarios, robot, source=str(config_path), key="scenarios.explicit")
            else:
                with _progress() as progress, interruptible() as check_interrupt:
                    task = progress.add_task("scenarios", total=sc.count, info="")

                    def on_try(result, accepted: int) -> None:
                        check_interrupt()
                        tries = result.index + 1
                        rate = 100 * accepted / tries
                        progress.update(task, completed=accepted,
                                        info=f"tries {tries}  accepted {accepted}  rate {rate:.1f} %")

                    try:
                        sset = search_scenarios(config, workers=jobs, on_try=on_try, resume_from=previous,
                                                on_checkpoint=lambda partial: write_scenarios(out_path, partial,
                                                                                              config, robot.urdf),
                                                urdf=robot.urdf)
                        check_interrupt()  # one that came while the workers were being ended
                    except (RuntimeError, ConfigError) as exc:
                        raise UsageError(f"{config_path}: {exc}") from None
                    except KeyboardInterrupt:
                        progress.stop()
                        console.print(f"[yellow]interrupted:[/] {out_path} holds the search so far (marked "
                                      "incomplete); continue with --resume", soft_wrap=True)
                        raise typer.Exit(130) from None
            write_scenarios(out_path, sset, config, robot.urdf)
    elapsed = time.perf_counter() - started
    found = f"{sset.accepted} explicit scenarios stored" if sc.explicit else \
        f"{sset.accepted} scenarios from {sset.tries} tries ({100 * sset.accepted / max(sset.tries, 1):.1f} % accepted)"
    out.print(f"{found} in {elapsed:.1f} s -> {out_path}")


def _note_robot(scenarios_path: Path, searched: str | None, robot) -> None:
    """A note when the robot's URDF is not ``searched``, the text the scenarios were found with (--config names
    a URDF edited since, or another robot): the run then simulates them on another robot."""
    from ..store import urdf_sha256

    if searched is not None and searched != robot.urdf:
        _note(f"{scenarios_path}: its scenarios were found with another URDF text (SHA-256 "
              f"{urdf_sha256(searched)[:12]}) than the robot's now ({urdf_sha256(robot.urdf)[:12]}): they are "
              "simulated on the robot of now")


def _note_no_key(config_path: Path) -> None:
    """A note when a config file sets no key (empty, or comments only): the study is then the paper's own."""
    from ..yaml_text import load_yaml

    # Read again, so only a regular file: a pipe (<(cat CONFIG)) gives its text once, to load_config.
    if config_path.is_file() and not load_yaml(config_path.read_text(encoding="utf-8")):
        _note(f"{config_path} sets no key: the paper's setup (configs/paper.yaml) throughout")


def _note_duration(config_path: Path | None, duration: float, drawn_duration: float) -> None:
    """A note when --config simulates another duration [s] than the scenarios were found with: its goals are then
    judged at another time than theirs (and than a run of the stored config)."""
    from ..config import STEP_TOL

    if config_path is not None and abs(duration - drawn_duration) > STEP_TOL:
        _note(f"{config_path}: simulation.duration {duration:g} s, where the scenarios "
              f"were found with {drawn_duration:g} s: this run's goals are judged at {duration:g} s ('safeqp "
              f"compare --until {drawn_duration:g}' judges it at the scenarios' time)")


def _note_human(config, robot, scenarios, drawn_duration: float) -> None:
    """Say what makes a run's human model or motion read differently from the paper's point human.

    ``drawn_duration`` [s] is the duration of the config the scenarios were drawn (or given) with: their
    paths go on to that time and no further."""
    from ..config import STEP_TOL
    from ..scenarios import starts_in_contact

    if config.human.model is not None:
        data = robot.create_data()
        touching = [i for i, s in enumerate(scenarios) if starts_in_contact(config, robot, data, s)]
        if touching:
            _note(f"the human model touches the robot at the start of {len(touching)} of "
                  f"{len(scenarios)} scenarios ({', '.join(map(str, touching))}): they start in contact "
                  "(a search with this config rejects such tries)")
    if config.limits.mass_model == "robot" and any(s.moving for s in scenarios):
        _note("the human moves and limits.mass_model is robot: at stiff robot points "
              "(J_ap near 0) E_imp = 1/2 m_ap v^2 grows without bound; limits.mass_model: reduced bounds "
              "it by the human's mass")
    duration = config.simulation.duration
    if duration > drawn_duration + STEP_TOL:
        # A path that lasts to the drawing duration was cut there (a walk through, a constant velocity).
        cut = [i for i, s in enumerate(scenarios) if (s.walk_end() or -math.inf) >= drawn_duration - STEP_TOL]
        if cut:
            _note(f"the human walks up to t = {drawn_duration:g} s in {len(cut)} of "
                  f"{len(scenarios)} scenarios, where their stored paths end (the scenarios' own duration); "
                  f"this run lasts {duration:g} s, and there the human stands for the rest")


@app.command("run")
def run_cmd(
    scenarios_path: Annotated[
        Path, typer.Option("--scenarios", "-s", help="scenarios file from find-scenarios")
    ] = Path("results/scenarios.h5"),
    config_path: Annotated[
        Optional[Path], typer.Option("--config", "-c", help="YAML config to use instead of the one stored with "
                                     "the scenarios; its success test applies, its other scenarios keys are replaced "
                                     "by the stored ones, which say how the file's scenarios were drawn")
    ] = None,
    with_only: Annotated[bool, typer.Option(
        "--with-constraints", help="run only the arm with the safety constraints [default: both arms]")] = False,
    without_only: Annotated[bool, typer.Option(
        "--without-constraints", help="run only the arm without them [default: both arms]")] = False,
    out_path: Annotated[Path, typer.Option("--out", "-o", help="run file to write")] = Path("results/run.h5"),
    workers: WorkersOpt = None,
    executor: ExecutorOpt = "local",
    scheduler: SchedulerOpt = None,
    resume: Annotated[bool, typer.Option("--resume", help="continue an interrupted run from its checkpoints")] = False,
    overwrite: OverwriteOpt = False,
) -> None:
    """Simulate every scenario with and/or without the safety constraints and store every trace.

    With one arm flag, that arm is added to the output file next to the other arm if the file already
    holds it for the same scenarios and config. Every finished scenario is checkpointed in OUT.parts/,
    so an interrupted run continues with --resume.
    """
    from ..scenarios import check_scenarios
    from ..store import RunWriter, read_scenarios, stored_urdf
    from ..study import run_arms

    arms = ("with",) if with_only else ("without",) if without_only else ("without", "with")
    with _user_errors():
        if with_only and without_only:
            raise UsageError("--with-constraints and --without-constraints: give one of them, or neither for both arms")
        if not (scenarios_path.exists() or scenarios_path.is_symlink()):
            raise UsageError(f"{scenarios_path}: file not found; make it with 'safeqp find-scenarios CONFIG --out "
                             f"{scenarios_path}', or give the scenarios file with --scenarios")
        sset, stored_config, digest = read_scenarios(scenarios_path)
        if not sset.complete:
            raise UsageError(f"{scenarios_path}: an interrupted scenario search ({sset.accepted} found so far); "
                             "finish it with 'safeqp find-scenarios CONFIG --resume'")
        config = with_scenarios_of(load_config(config_path), stored_config) if config_path else stored_config
        if config_path:
            _note_no_key(config_path)
        # The stored config runs on the robot the scenarios were found with: the URDF text the file holds.
        searched = stored_urdf(scenarios_path)
        robot = _load_robot(config, str(config_path) if config_path else f"{scenarios_path}:/config",
                            stored=config_path is None, urdf=None if config_path else searched)
        check_scenarios(sset.scenarios, robot, source=str(scenarios_path))
        _check_writable(out_path)
        if out_path.resolve() == scenarios_path.resolve():
            raise UsageError(f"{out_path}: the scenarios file itself; write the run to another --out")
        _check_folder(out_path.parent)
        _note_human(config, robot, sset.scenarios, stored_config.simulation.duration)
        _note_robot(scenarios_path, searched, robot)
        _note_duration(config_path, config.simulation.duration, stored_config.simulation.duration)
        writer = RunWriter(out_path, sset, digest, config, arms, urdf=robot.urdf)
        jobs = _executor(executor, workers, scheduler)
        if resume and not overwrite and writer.finished():
            out.print(f"{out_path}: the run is already complete ({sset.accepted} scenarios, arm(s) "
                      f"{', '.join(arms)}); nothing to resume")
            return
        writer.open(resume=resume, overwrite=overwrite)
        started = time.perf_counter()
        reached = {arm: 0 for arm in arms}
        with _space_errors(out_path, "the finished scenarios (marked incomplete)"), _progress() as progress, \
                interruptible() as check_interrupt:
            task = progress.add_task("scenarios", total=sset.accepted * len(arms), info="")

            def on_done(arm: str, index: int, outcome) -> None:
                check_interrupt()
                if outcome is not None and outcome.goal_reached:
                    reached[arm] += 1
                info = "  ".join(f"{a}: goal {n}" for a, n in reached.items())
                progress.update(task, advance=1, info=info + ("" if outcome is not None else "  (resumed)"))

            try:
                run_arms(config, sset, arms, writer, workers=jobs, resume=resume, on_done=on_done)
                check_interrupt()  # one that came while the workers were being ended
            except KeyboardInterrupt:
                progress.stop()
                writer.sync()  # the signal may have come between a checkpoint and its index
                console.print(
                    f"[yellow]interrupted:[/] {out_path} holds the finished scenarios (marked incomplete); "
                    "continue with --resume",
                    soft_wrap=True,
                )
                raise typer.Exit(130) from None
            complete = writer.finish()
    note = "" if complete else " (incomplete: an arm kept from the earlier file is partial)"
    out.print(f"{sset.accepted} scenarios x {len(arms)} arm(s) in {time.perf_counter() - started:.1f} s -> "
              f"{out_path}{note}")
