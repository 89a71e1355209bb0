"""The command line's rough edges, each fixed: one-line errors before anything starts, a
reader that goes away, Zenoh's errors without its source paths."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from fleet_harness import REPO, Fleet, zenfleet
from zenfleet import up

pytestmark = pytest.mark.integration


def _one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    return lines[0]


def test_a_busy_router_port_is_one_line_without_source_paths(fleet: Fleet) -> None:
    fleet.start_router()
    second = zenfleet("router", "--listen", fleet.endpoint)
    assert second.returncode == 1
    line = _one_line(second.stderr)
    assert (
        line == f"zenfleet router: error: cannot listen on {fleet.endpoint}: Address already in use"
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("--controller", "nosuch"), "invalid choice: 'nosuch'"),
        (("--controller", "papr"), "did you mean paper"),
        (("--web-port", "9191"), "--web-port needs --rerun serve"),
        (("--rerun", "serve", "--web-port", "9191", "--grpc-port", "9191"), "must differ"),
        (("--rerun", "srve"), "did you mean serve"),
    ],
)
def test_up_refuses_bad_options_before_starting_anything(
    tmp_path: Path, args: tuple[str, ...], needle: str
) -> None:
    result = zenfleet("up", *args, cwd=tmp_path)
    assert result.returncode == 2
    assert needle in _one_line(result.stderr)
    assert list(tmp_path.iterdir()) == []  # no out/ folder, no logs: nothing was started


@pytest.mark.parametrize(
    "args", [("scenarios",), ("--help",), ("echo", "--help"), ("operator", "--help")]
)
def test_a_reader_that_went_away_is_not_an_error(args: tuple[str, ...]) -> None:
    read, write = os.pipe()
    os.close(read)  # `| head -1` that has already exited: every write fails with EPIPE
    try:
        result = subprocess.run(
            [sys.executable, "-m", "zenfleet", *args],
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            cwd=REPO,
            timeout=60,
            check=False,
        )
    finally:
        os.close(write)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""


def _completions(line: str, tmp_path: Path) -> list[str]:
    """What the shell's tab would offer after ``line`` (argcomplete's protocol, as bash runs
    it: the program itself with the line in its environment)."""
    out = tmp_path / "completions"
    env = {
        **os.environ,
        "_ARGCOMPLETE": "1",
        "COMP_LINE": line,
        "COMP_POINT": str(len(line)),
        "_ARGCOMPLETE_STDOUT_FILENAME": str(out),
        "_ARGCOMPLETE_IFS": "\n",
    }
    zenfleet = Path(sys.executable).parent / "zenfleet"
    subprocess.run([str(zenfleet)], env=env, timeout=60, check=False, capture_output=True)
    return out.read_text().split("\n")


def test_the_shell_completes_verbs_options_and_choices(tmp_path: Path) -> None:
    assert {"echo", "hz"} <= {w.strip() for w in _completions("zenfleet ", tmp_path)}
    assert [w.strip() for w in _completions("zenfleet up --sc", tmp_path)] == ["--scenario"]
    assert {w.strip() for w in _completions("zenfleet up --rerun ", tmp_path)} == set(
        up.RERUN_MODES
    )
    assert {w.strip() for w in _completions("zenfleet operator go", tmp_path)} == {"goto"}
