"""What every command shares: the app, its consoles, usage errors, output checks, progress and options."""

from __future__ import annotations

import errno
import os
import shutil
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Iterator, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.measure import Measurement
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from ..config import Config, ConfigError
from ..interrupts import interruptible
from ..parallel import SchedulerUnreachable, check_scheduler, default_workers
from ..robot import RobotModelError


app = typer.Typer(
    name="safeqp",
    help=(
        "Human-safety QP constraints for robot control: reproduce and extend the study of impact-energy "
        "and contact-force limits on a 6-DoF manipulator.\n\n"
        "Typical use:  safeqp find-scenarios configs/paper.yaml;  safeqp run;  safeqp analyze results/run.h5"
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode="markdown",
)
#: Columns of the output when it goes to a file or pipe: rich would wrap tables of numbers at 80.
PIPED_WIDTH = 160


def _width(stream) -> int | None:
    """None (the terminal's width, or COLUMNS when set) unless ``stream`` is a file or pipe: then PIPED_WIDTH."""
    if os.environ.get("COLUMNS") or stream is None:  # a closed stream (``cmd >&-``): sys.stdout is None
        return None
    try:
        return None if stream.isatty() else PIPED_WIDTH
    except (AttributeError, OSError, ValueError):  # no isatty, or a closed file
        return None


console = Console(stderr=True, width=_width(sys.stderr))
out = Console(width=_width(sys.stdout))

EXIT_USAGE = 2


def _note(text: str) -> None:
    """Print ``note: TEXT`` on stderr, escaped: paths and units in brackets ("configs/[v2].yaml", "[kg]") are text,
    not rich markup."""
    console.print("[yellow]note:[/] " + escape(text), soft_wrap=True)


def _error(text: str) -> None:
    """Print ``error: TEXT`` on stderr, escaped as ``_note``."""
    console.print("[bold red]error:[/] " + escape(text), highlight=False, soft_wrap=True)


class UsageError(Exception):
    """A problem with the user's inputs or outputs."""


@contextmanager
def _user_errors() -> Iterator[None]:
    from ..store import StoreError

    try:
        yield
    except (ConfigError, StoreError, RobotModelError, UsageError, SchedulerUnreachable) as exc:
        _error(str(exc))  # messages carry units in brackets ("human.mass [kg]"), which markup would drop
        raise typer.Exit(EXIT_USAGE) from None


#: errno of a full device and of an exhausted disk quota.
_NO_SPACE = (errno.ENOSPC, errno.EDQUOT)


@contextmanager
def _space_errors(out_path: Path, kept: str, resume: bool = True) -> Iterator[None]:
    """A device that fills up while a long command writes ``out_path``: an error that names the file and says
    what is kept (``kept``, e.g. "the finished scenarios") and, with ``resume``, that --resume goes on from
    there; exit code 1 instead of a traceback. Checkpoints and index files are each written under a temporary
    name and renamed (store), so what was written before the failing write is whole."""
    try:
        yield
    except OSError as exc:
        # h5py reports the errno in its message ("errno = 28") rather than in exc.errno.
        if exc.errno not in _NO_SPACE and "errno = 28" not in str(exc) and "No space left" not in str(exc):
            raise
        then = "continue with --resume" if resume else "run the command again"
        _error(f"no space left on the device writing {exc.filename or out_path}: {out_path} keeps {kept}; free "
               f"space and {then}")
        raise typer.Exit(1) from None


def _distinct(paths: list[Path]) -> list[Path]:
    """The resolved ``paths``; a file given twice (under any name) is refused."""
    resolved = [p.resolve() for p in paths]
    for i, p in enumerate(resolved):
        if p in resolved[:i]:
            raise UsageError(f"{paths[i]}: given twice")
    return resolved


def _check_labels(labels: list[str], distinct: bool = True) -> None:
    """Refuse an empty --label, and (``distinct``) one given to two rows: tables and pools find rows by label."""
    for i, name in enumerate(labels):
        if not name.strip():
            raise UsageError(f"--label number {i + 1} is empty; give every row a name")
        if distinct and name in labels[:i]:
            raise UsageError(f"--label {name!r} given twice; each row needs a name of its own")


def _check_output(path: Path, overwrite: bool, what: str = "output file", option: str = "--out",
                  make_folder: bool = True) -> None:
    """Refuse an existing file without --overwrite, and a path that cannot be a file (``_check_writable``);
    make sure its folder is writable now (``make_folder`` False: that it could be made, without making it).
    ``option`` names the option that gave ``path``."""
    if _check_writable(path, option) and not overwrite:
        raise UsageError(f"{path}: {what} exists; pass --overwrite to replace it, or choose another {option}")
    if make_folder:
        _check_folder(path.parent)
        return
    nearest = next(p for p in (path.parent.absolute(), *path.parent.absolute().parents) if p.exists())
    if not nearest.is_dir():
        raise UsageError(f"{path}: {nearest} is not a folder; choose another {option}")
    if not os.access(nearest, os.W_OK | os.X_OK):
        raise UsageError(f"{path.parent}: cannot write there (permission denied in {nearest})")


def _check_writable(path: Path, option: str = "--out") -> bool:
    """Whether a regular file is at ``path``; refuse a path that no file can be written to: a name the system
    rejects, or a folder, device or pipe there (--overwrite must never replace those). ``option`` names the
    option that gave ``path``."""
    # The file is written under a temporary name beside it, and a run keeps its checkpoints in NAME.parts.
    beside = max(len(f".{path.name}.{os.getpid()}.tmp".encode()), len(f"{path.name}.parts".encode()))
    longest = _name_max(path.parent)
    if beside > longest:
        raise UsageError(f"{path}: name too long (the names written beside it reach {beside} bytes, more than the "
                         f"{longest} of a file name here); choose a shorter {option}")
    try:
        if not (path.exists() or path.is_symlink()):
            return False
    except OSError as exc:
        raise UsageError(f"{path}: cannot write there ({exc.strerror})") from None
    if not path.is_file():
        kind = "a folder" if path.is_dir() else "not a regular file (a device, pipe or broken link)"
        raise UsageError(f"{path}: {kind}; choose another {option}")
    return True


def _name_max(folder: Path) -> int:
    """Longest file name [bytes] in ``folder`` (or the nearest folder above it that exists)."""
    for candidate in (folder, *folder.absolute().parents):
        if candidate.is_dir():
            try:
                return os.pathconf(candidate, "PC_NAME_MAX")
            except (OSError, ValueError):
                break
    return 255  # POSIX file systems' usual limit


@contextmanager
def _staged(folder: Path) -> Iterator[Path]:
    """A hidden folder inside ``folder`` for a command's outputs, written under their own names; when the
    command succeeds each is renamed into ``folder`` (replacing a file --overwrite allowed), and the hidden
    folder is removed whatever happens. So an interrupted or failed command leaves none of its outputs
    behind, rather than some of them or one cut short (a GIF's writer saves the frames it has on Ctrl-C)."""
    folder.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".safeqp-", dir=folder))
    try:
        with interruptible():  # SIGTERM (timeout, kill, a batch system) as Ctrl-C: the hidden folder goes too
            yield stage
        for written in sorted(stage.iterdir()):
            os.replace(written, folder / written.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _check_folder(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".safeqp-write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"{folder}: cannot write there ({exc.strerror})") from None


def _load_robot(config: Config, source: str, stored: bool = False, urdf: str | None = None):
    """The robot of ``config``; a bad URDF, robot key or controller task that does not fit the robot is
    reported with the config it came from.

    ``stored``: the config is the one a result file recorded, whose ``robot.urdf`` is the
    absolute path of the machine and checkout that made it; ``urdf``, that file's stored URDF text
    (``store.stored_urdf``), builds the robot instead of the path, so that the file draws with its own robot
    wherever it is read.
    """
    from ..robot import load_robot
    from ..tasks import build_tasks

    try:
        robot = load_robot(config.robot, urdf=urdf)
        build_tasks(config, robot)
        return robot
    except RobotModelError as exc:
        hint = ""
        if stored and urdf is None and not Path(config.robot.urdf).is_file():
            hint = ("; the file was made in another checkout or on another machine: pass --config with the "
                    "study's YAML (its robot.urdf resolves against the YAML's folder)")
        raise RobotModelError(f"{source}: {exc}{hint}") from None


def _progress() -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


WorkersOpt = Annotated[
    Optional[int], typer.Option("--workers", "-j", min=1, help="worker processes [default: the machine's cores]")
]
OverwriteOpt = Annotated[bool, typer.Option("--overwrite", help="replace an existing output file")]
ExecutorOpt = Annotated[
    str,
    typer.Option("--executor", help="'local' worker processes, or 'dask' to send the tasks to a Dask cluster"),
]
SchedulerOpt = Annotated[
    Optional[str], typer.Option("--scheduler", help="Dask scheduler address (tcp://HOST:PORT) for --executor dask")
]


def _executor(kind: str, workers: int | None, scheduler: str | None):
    from ..parallel import Executor

    if kind not in ("local", "dask"):
        raise UsageError(f"--executor must be 'local' or 'dask', not {kind!r}")
    if kind == "dask" and not scheduler:
        raise UsageError("--executor dask needs --scheduler tcp://HOST:PORT")
    if kind == "dask":
        try:
            from distributed.comm.addressing import parse_address, parse_host_port
        except ImportError:
            raise UsageError("--executor dask needs the cluster extra: pip install 'safeqp[cluster]'") from None
        try:
            parse_host_port(parse_address(scheduler)[1])
        except ValueError as exc:  # checked here: a client given a bad address does not end its own threads
            problem = "its port is not a number" if "invalid literal" in str(exc) else str(exc)
            raise UsageError(f"--scheduler {scheduler!r}: {problem}; give the scheduler as tcp://HOST:PORT") from None
    most = LOCAL_WORKERS_PER_CORE * default_workers()
    if kind == "local" and workers is not None and workers > most:
        raise UsageError(f"--workers {workers}: at most {most} local worker processes on this machine "
                         f"({LOCAL_WORKERS_PER_CORE} per core); a cluster takes --executor dask")
    executor = Executor(kind, workers or default_workers(), scheduler)
    check_scheduler(executor)  # before any output: an absent scheduler leaves nothing to clean up
    return executor


#: Local worker processes per core at most: more only wait for the cores, each holding a robot model.
LOCAL_WORKERS_PER_CORE = 4



def _table(title: str, headers: list[str], rows: list[list[str]], label_header: str = "") -> Table:
    """A rich table whose label column (header ``label_header``) is left-aligned and the others right-aligned."""
    table = Table(title=escape(title), title_justify="left")
    for h in headers:
        table.add_column(escape(h), justify="left" if h == label_header else "right", overflow="fold")
    for row in rows:
        table.add_row(*map(escape, row))  # units such as [s] are text, not rich markup
    return table


def _print_wide_table(title: str, headers: list[str], rows: list[list[str]], label_header: str = "") -> None:
    """One row per item if that fits the terminal unwrapped, else transposed (one column per item)."""
    table = _table(title, headers, rows, label_header)
    if Measurement.get(out, out.options.update_width(1_000_000), table).maximum > out.width:
        transposed = [[h, *(row[i] for row in rows)] for i, h in enumerate(headers) if i]
        table = _table(title, [headers[0], *(row[0] for row in rows)], transposed, headers[0])
    out.print(table)




def _times(n: int) -> str:
    """'1 time', '2 times'."""
    return f"{n} time" + ("" if n == 1 else "s")


ARM_CHOICES = ("with", "without", "both")


def _check_choice(option: str, value: str, choices: tuple[str, ...]) -> None:
    """Refuse an option value that is not one of ``choices``."""
    if value not in choices:
        listed = ", ".join(repr(c) for c in choices[:-1]) + f" or {choices[-1]!r}"
        raise UsageError(f"{option} must be {listed}, not {value!r}")




def _arms_asked(path: Path, run, arm: str) -> list[str]:
    """The arms of ``run`` that ``--arm`` asks for: ``arm``, or with "both" every arm the file holds."""
    from ..store import ARMS

    held = [a for a in ARMS if run.arms.get(a)]
    if not held:
        raise UsageError(f"{path}: holds no arm; run 'safeqp run' first")
    if arm != "both" and arm not in held:
        raise UsageError(f"{path}: has no arm {arm!r} (it holds: {', '.join(held)}); "
                         "pass --arm with one it holds, or --arm both")
    return held if arm == "both" else [arm]
