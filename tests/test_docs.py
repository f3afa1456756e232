"""The examples of the README and the docs run as printed.

Every ``safeqp`` command line of the pages and the Makefile names a command and options it has, and
every config file they name exists. Every ```python block of README.md and docs/*.md compiles and its
``safeqp_cli`` imports resolve. The examples of the library's pages are run: docs/api.md's blocks one after
the other in one namespace, as a reader pastes them into one session, and the README's and docs/store.md's
alone.
Their prose leaves a few names to the reader (a state q, dq; a start q0 and goal; obstacle points;
reference torques): ``READER`` gives those, and nothing else. The pages' examples on results of
``make heldout`` (docs/heldout.md, docs/horizon.md) only compile here: they read minutes of
simulation.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import numpy as np
import pytest
import typer.main

from cli_helpers import invoke
from conftest import QUICK_GOAL, QUICK_Q0
from safeqp_cli.cli import app

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_BLOCK = re.compile(r"^( *)```python\n(.*?)^\1```", re.S | re.M)
_SHELL = re.compile(r"^( *)```(?:sh|bash|console|shell)\n(.*?)^\1```", re.S | re.M)
_SPAN = re.compile(r"`([^`\n]*\bsafeqp [^`\n]*)`")
_USE = re.compile(r"\bsafeqp ([a-z][a-z0-9-]*)(.*?)(?=\bsafeqp |$)")
_LONG_OPTION = re.compile(r"(?<![\w/-])(--[a-z][a-z0-9-]*)")
#: A config path as the pages and the Makefile write one (not a pattern such as configs/human_study/NAME.yaml).
_CONFIG = re.compile(r"(?<![\w/$.-])configs/[a-z0-9_/.-]*[a-z0-9]\.yaml\b")


def python_blocks(path: Path) -> list[str]:
    """The ```python blocks of a Markdown page, dedented by their fence's indent (a block in a list item)."""
    blocks = []
    for indent, body in _BLOCK.findall(path.read_text(encoding="utf-8")):
        blocks.append("".join(line[len(indent):] for line in body.splitlines(keepends=True)))
    return blocks


def _shell_lines(text: str) -> list[str]:
    """The lines of a shell text with their continuations joined and their comments dropped."""
    return [line.split("#")[0] for line in text.replace("\\\n", " ").splitlines()]


def command_uses(path: Path) -> list[tuple[str, str, bool]]:
    """(command, what follows it up to the end of its shell command, in a shell block) of every ``safeqp``
    use of a page's shell blocks and code spans (a Makefile: of every line)."""
    text = path.read_text(encoding="utf-8")
    if path.name == "Makefile":
        pieces = [(line, True) for line in _shell_lines(text)]
    else:
        pieces = [(line, True) for _, body in _SHELL.findall(text) for line in _shell_lines(body)]
        pieces += [(span, False) for span in _SPAN.findall(text)]
    uses = []
    for piece, shell in pieces:
        for match in _USE.finditer(piece):
            # In a shell line the command ends at ; && | or >; a code span is one usage line ([--arm with|both]), or
            # a message that quotes a command ('safeqp find-scenarios CONFIG', then prose).
            rest = re.split(r";|&&|\||>", match.group(2))[0] if shell else match.group(2).split("'")[0]
            uses.append((match.group(1), rest, shell))
    return uses


def _reader_names() -> dict[str, object]:
    """What the pages' prose leaves to the reader: a state near the paper's reference start [rad, rad/s],
    that start and its goal [m], obstacle points [m] and reference torques [N m]."""
    return {
        "q": np.array(QUICK_Q0), "dq": np.full(len(QUICK_Q0), 0.3),
        "q0": list(QUICK_Q0), "goal": list(QUICK_GOAL),
        "obstacles": np.array([[0.6, 0.2, 0.15]]),
        "tau_ref": np.zeros(len(QUICK_Q0)), "tau_star": np.zeros(len(QUICK_Q0)),
    }


def _run(block: str, name: str, namespace: dict) -> None:
    exec(compile(block, name, "exec"), namespace)  # noqa: S102 - the pages' own examples


@pytest.fixture(scope="module")
def reader_folder(tmp_path_factory, wire_scenarios, write_config):
    """A folder as the pages assume it: configs/ of the repository and a results/run.h5 of both arms with
    40 scenarios (the show example draws scenario 39), each the first of ``wire_scenarios``, 0.2 s long."""
    folder = tmp_path_factory.mktemp("reader")
    (folder / "configs").symlink_to(ROOT / "configs", target_is_directory=True)
    config = write_config(folder / "study.yaml", duration=0.2, explicit=[wire_scenarios[0]] * 40)
    results = folder / "results"
    for args in (("find-scenarios", config, "--out", results / "scenarios.h5"),
                 ("run", "-s", results / "scenarios.h5", "-o", results / "run.h5", "-j", "1")):
        result = invoke(*args)
        assert result.exit_code == 0, result.text
    return folder


@pytest.mark.parametrize("page", [*PAGES, ROOT / "Makefile"], ids=lambda p: p.name)
def test_command_lines_name_commands_and_options_that_exist(page):
    group = typer.main.get_command(app)
    options = {name: {"--help"} | {o for p in cmd.params for o in (*p.opts, *p.secondary_opts)}
               for name, cmd in group.commands.items()}
    wrong = []
    for command, rest, shell in command_uses(page):
        if command not in options:
            if shell:  # in prose "safeqp or ..." is no command line
                wrong.append(f"no command {command!r}: safeqp {command}{rest}")
            continue
        wrong += [f"safeqp {command} has no {option}" for option in _LONG_OPTION.findall(rest)
                  if option not in options[command]]
    assert not wrong, wrong


@pytest.mark.parametrize("page", [*PAGES, ROOT / "Makefile"], ids=lambda p: p.name)
def test_config_files_named_exist(page):
    missing = sorted({m for m in _CONFIG.findall(page.read_text(encoding="utf-8")) if not (ROOT / m).exists()})
    assert not missing, missing


def test_the_checks_find_what_they_look_for(tmp_path):
    """The patterns above see a command line, its options and a config path where the pages write them."""
    page = tmp_path / "page.md"
    page.write_text("Run `safeqp compare A.h5 --arm with|both [--out DIR]`:\n\n```sh\n"
                    "safeqp run -s s.h5 \\\n  -c configs/safest.yaml --resume; safeqp analyze r.h5  # --no\n```\n")
    uses = [(command, rest.split(), shell) for command, rest, shell in command_uses(page)]
    assert uses == [("run", ["-s", "s.h5", "-c", "configs/safest.yaml", "--resume"], True), ("analyze", ["r.h5"], True),
                    ("compare", ["A.h5", "--arm", "with|both", "[--out", "DIR]"], False)]
    assert _CONFIG.findall(page.read_text()) == ["configs/safest.yaml"]
    assert _LONG_OPTION.findall(" --arm with|both [--out DIR] -s x--y") == ["--arm", "--out"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_block_compiles_and_its_imports_resolve(page):
    for i, block in enumerate(python_blocks(page)):
        tree = ast.parse(block, f"{page.name} block {i + 1}")
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("safeqp_cli"):
                module = importlib.import_module(node.module)
                for alias in node.names:
                    assert hasattr(module, alias.name), f"{page.name} block {i + 1}: {node.module}.{alias.name}"


def test_the_pages_hold_the_blocks_run_here():
    """A page that loses or gains an example changes what the tests below run: they must follow."""
    counts = {page.name: len(python_blocks(page)) for page in PAGES}
    assert counts["api.md"] == 8 and counts["README.md"] == 1 and counts["store.md"] == 2


def test_api_examples_run_in_order(reader_folder, monkeypatch):
    monkeypatch.chdir(reader_folder)
    namespace = _reader_names()
    for i, block in enumerate(python_blocks(ROOT / "docs" / "api.md")):
        _run(block, f"api.md block {i + 1}", namespace)
    # What the examples say they give.
    assert namespace["trace"].approach_energy.shape[0] == namespace["config"].simulation.samples
    assert namespace["rows"].variable == "torque"
    assert np.isfinite(namespace["tau"]).all() and namespace["status"].usable
    assert len(namespace["spheres"].radii) == 31
    assert namespace["frames"] == 5 and (reader_folder / "scenario.gif").stat().st_size > 0
    assert (reader_folder / "dashboard.png").exists() and (reader_folder / "steps.png").exists()
    assert all(isinstance(s.together, float) for s in namespace["steps"])  # v* of every row, at each step asked


def test_readme_example_runs():
    namespace = _reader_names()
    (block,) = python_blocks(ROOT / "README.md")
    _run(block, "README.md", namespace)
    assert namespace["rows"].A.shape[1] == len(QUICK_Q0)


def test_store_examples_run(reader_folder, monkeypatch):
    monkeypatch.chdir(reader_folder)
    reading, table = python_blocks(ROOT / "docs" / "store.md")
    namespace: dict = {}
    _run(reading, "store.md block 1", namespace)
    assert namespace["energy"].shape == (101, 1)
    pytest.importorskip("pandas", reason="the second example of docs/store.md uses pandas, not a dependency")
    _run(table, "store.md block 2", namespace)
    assert len(namespace["df"]) == 101


def test_api_table_of_recorded_quantities_is_the_trace_fields():
    """docs/api.md's table gives every recorded field with the unit, shape and meaning the store writes."""
    from safeqp_cli.trace import TRACE_FIELDS

    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    section = text.split("## Recorded quantities", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `(\w+)` \| (.*?) \| (.*?) \| (.*?) \|$", section, re.M)
    assert rows == [(f.name, f.unit, f.shape, f.description) for f in TRACE_FIELDS]


def test_own_controller_example_holds_the_limits_and_reaches_its_goal():
    """examples/own_controller.py: a PD controller of its own under safest.yaml's rows stays under E_lim (it
    slows before the human and never presses on it) and still reaches its goal; the same controller alone meets
    the human far over E_lim and presses on it."""
    import runpy

    example = runpy.run_path(str(ROOT / "examples" / "own_controller.py"))
    safe, alone = example["run"](), example["run"](constrained=False)
    assert safe["energy_ratio"] <= 1.0 and safe["force_ratio"] == 0.0
    assert safe["goal_error_rad"] < 0.01
    assert alone["energy_ratio"] > 5.0 and alone["force_ratio"] > 0.0  # it touches the human


def test_readme_command_table_lists_every_option():
    """Each command's row of the README's command table names every option the command has (--help aside; of a
    --study/--no-study pair, either)."""
    group = typer.main.get_command(app)
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    rows = dict(re.findall(r"^\| `safeqp ([a-z-]+)([^`]*)` \|", text, re.M))
    assert sorted(rows) == sorted(group.commands)
    for name, command in group.commands.items():
        listed = set(_LONG_OPTION.findall(rows[name]))
        missing = [p.opts[0] for p in command.params if p.opts[0].startswith("--") and p.opts[0] != "--help"
                   and not listed & {*p.opts, *p.secondary_opts}]
        assert not missing, (name, missing)
