"""Helpers of the command-line tests: run ``safeqp`` in this process and check usage errors."""

from __future__ import annotations

import re

import pytest
from typer.testing import CliRunner

from safeqp_cli import cli
from safeqp_cli.cli import app

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def invoke(*args):
    """Run ``safeqp ARGS`` with a wide terminal; the result's ``text`` is its output without colour codes.

    The help is drawn for COLUMNS; the command line's own consoles were made at import and are widened
    for the call, so that messages holding long tmp_path paths are not wrapped.
    """
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli.console, "width", 1000)
        mp.setattr(cli.out, "width", 1000)
        result = CliRunner(env={"COLUMNS": "240", "NO_COLOR": "1"}).invoke(app, [str(a) for a in args])
    result.text = _ANSI.sub("", result.output)
    return result


def assert_usage_error(result, *fragments: str) -> None:
    """Exit code 2, a message holding every fragment, no traceback."""
    assert result.exit_code == 2, result.text
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.text
    for fragment in fragments:
        assert fragment in result.text, (fragment, result.text)


def interrupt_search_at(monkeypatch, stop_at: int) -> None:
    """Make an in-process (one worker) scenario search raise KeyboardInterrupt when it reaches try ``stop_at``.

    The search consumes the tries of each task in order; the patched task hands them over one by
    one, so tries 0 .. stop_at-1 are taken in, exactly as a Ctrl-C arriving at try ``stop_at``.
    """
    import safeqp_cli.scenarios as scenarios

    real = scenarios.evaluate_tries

    def interrupted(config, robot, context, indices):
        for result in real(config, robot, context, indices):
            if result.index == stop_at:
                raise KeyboardInterrupt
            yield result

    monkeypatch.setattr(scenarios, "evaluate_tries", interrupted)
