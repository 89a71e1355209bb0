"""Install Debian packages a test needs when they are missing (tests run as root, like CI)."""

from __future__ import annotations

import os
import subprocess


def installed(package: str) -> bool:
    result = subprocess.run(
        ["dpkg-query", "-W", "-f=${Status}", package], capture_output=True, text=True, check=False
    )
    return "install ok installed" in result.stdout


def ensure_packages(*packages: str) -> None:
    """``apt-get install`` whichever of ``packages`` is not installed yet."""
    missing = [p for p in packages if not installed(p)]
    if not missing:
        return
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    subprocess.run(["apt-get", "update", "-qq"], check=True, env=env, timeout=600)
    subprocess.run(
        ["apt-get", "install", "-y", "-qq", "--no-install-recommends", *missing],
        check=True,
        env=env,
        timeout=1200,
    )
