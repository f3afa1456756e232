"""The Python examples of the README and the docs run as printed.

Every ```python block of README.md and docs/*.md compiles and its ``safeqp_cli`` imports resolve.
The examples of the library's pages are run: docs/api.md's blocks one after the other in one
namespace, as a reader pastes them into one session, and the README's and docs/store.md's alone.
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

from cli_helpers import invoke
from conftest import QUICK_GOAL, QUICK_Q0

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_BLOCK = re.compile(r"^( *)```python\n(.*?)^\1```", re.S | re.M)


def python_blocks(path: Path) -> list[str]:
    """The ```python blocks of a Markdown page, dedented by their fence's indent (a block in a list item)."""
    blocks = []
    for indent, body in _BLOCK.findall(path.read_text(encoding="utf-8")):
        blocks.append("".join(line[len(indent):] for line in body.splitlines(keepends=True)))
    return blocks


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
    assert [s.step for s in namespace["steps"]] == [1203, 1208]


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
