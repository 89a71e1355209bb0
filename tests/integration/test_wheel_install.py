"""The wheel a user builds (``python -m build``) installs in a fresh venv outside the repository
and runs ``zenfleet up`` with its built-in scenarios from another folder.

The wheel is built from the repository as a user would; the venv is new and gets the wheel
alone (``--no-deps``). Its dependencies (zenoh, numpy, rerun …) are those of the test
environment, reached through a path file: installing them again from the index would only
measure the network, and the zenfleet code that runs is the wheel's, which is checked.
"""

from __future__ import annotations

import json
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from fleet_harness import REPO, free_port

pytestmark = pytest.mark.integration


def _run(*argv: str | Path, cwd: Path, timeout_s: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(a) for a in argv],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout_s,
        check=False,
        stdin=subprocess.DEVNULL,
    )


@pytest.mark.timeout(600)
def test_a_built_wheel_installs_outside_the_repository_and_runs_up(tmp_path: Path) -> None:
    dist = tmp_path / "dist"
    built = _run(sys.executable, "-m", "build", "--wheel", "--outdir", dist, REPO, cwd=tmp_path)
    assert built.returncode == 0, built.stdout[-2000:] + built.stderr[-2000:]
    (wheel,) = dist.glob("zenfleet-*.whl")

    env_dir = tmp_path / "fresh"
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    purelib = _run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])",
                   cwd=tmp_path).stdout.strip()  # fmt: skip
    # The test environment's packages after the fresh venv's own (its .pth files unread, so
    # the repository's editable zenfleet is not on the path).
    (Path(purelib) / "deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    installed = _run(
        sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--quiet", wheel,
        cwd=tmp_path,
    )  # fmt: skip
    assert installed.returncode == 0, installed.stderr[-2000:]

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    zenfleet = env_dir / "bin" / "zenfleet"
    where = _run(python, "-c", "import zenfleet, zenfleet_world; print(zenfleet.__file__)",
                 cwd=elsewhere)  # fmt: skip
    assert where.stdout.strip().startswith(str(env_dir)), where.stdout + where.stderr
    version = _run(zenfleet, "--version", cwd=elsewhere)
    assert version.stdout.strip() == "zenfleet 0.1.0", version.stderr
    listed = _run(zenfleet, "scenarios", cwd=elsewhere)
    names = {line.split()[0] for line in listed.stdout.splitlines()}
    assert {"default", "lanes", "paper-moving"} <= names, listed.stdout + listed.stderr

    up = _run(
        zenfleet, "up", "--duration", "3", "--out", "run", "--no-progress",
        "--listen", f"tcp/127.0.0.1:{free_port()}", cwd=elsewhere,
    )  # fmt: skip
    assert up.returncode == 0, up.stdout[-3000:] + up.stderr[-3000:]
    summary = json.loads((elsewhere / "run" / "summary.json").read_text())
    assert summary["scenario"] == "default" and len(summary["agents"]) == 3
    assert summary["t_s"] >= 3.0
    assert (elsewhere / "run" / "fleet.rrd").stat().st_size > 0
    assert not (REPO / "run").exists()
