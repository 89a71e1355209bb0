"""A small DevTools protocol client for tests: headless Chromium over ``--remote-debugging-pipe``.

The pipe transport (fd 3: commands in, fd 4: replies and events out, each message JSON ending in
a NUL byte) needs no port and no websocket library. Chromium is the Debian package; the fixture
that uses this installs it when absent.
"""

from __future__ import annotations

import base64
import contextlib
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from apt_install import ensure_packages

# Flags that work as root in a closed network: no sandbox (root), software GL, and no
# background connections (they would be refused and slow the page down).
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--remote-debugging-pipe",
)


def ensure_chromium() -> str:
    """The chromium executable; installs Debian's ``chromium`` package when it is missing."""
    if shutil.which("chromium") is None:
        ensure_packages("chromium")
    found = shutil.which("chromium")
    assert found, "chromium is not on PATH after apt-get install chromium"
    return found


def _high(fd: int) -> int:
    moved = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
    os.close(fd)
    return moved


class CdpError(RuntimeError):
    pass


class Browser:
    """One headless Chromium with a page attached; ``call`` sends a command and waits for its
    reply (events are kept in ``events``)."""

    def __init__(self, *, width: int = 1400, height: int = 900) -> None:
        self._profile = tempfile.mkdtemp(prefix="zenfleet-chromium-")
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        # Move the child's ends above 9, so the shell's "3<&N 4>&M" never clobbers one of them.
        to_browser_r, from_browser_w = (_high(fd) for fd in (to_browser_r, from_browser_w))
        exe = ensure_chromium()
        # bash (dash cannot name fds above 9) puts our pipe ends on fds 3 and 4 for Chromium.
        script = f'exec "$0" "$@" 3<&{to_browser_r} 4>&{from_browser_w}'
        self.process = subprocess.Popen(
            [
                "bash",
                "-c",
                script,
                exe,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={self._profile}",
                f"--window-size={width},{height}",
                "about:blank",
            ],
            pass_fds=(to_browser_r, from_browser_w),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._buffer = b""
        self._next_id = 0
        self.events: list[dict[str, Any]] = []
        self.session_id: str | None = None
        try:
            target = self.call("Target.createTarget", {"url": "about:blank"}, browser=True)
            attached = self.call(
                "Target.attachToTarget",
                {"targetId": target["targetId"], "flatten": True},
                browser=True,
            )
            self.session_id = attached["sessionId"]
            self.call(
                "Emulation.setDeviceMetricsOverride",
                {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
            )
            self.call("Page.enable")
        except BaseException:
            self.close()
            raise

    def _send(self, message: dict[str, Any]) -> None:
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")

    def _receive(self, timeout_s: float) -> dict[str, Any] | None:
        deadline = time.monotonic() + timeout_s
        while b"\0" not in self._buffer:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            ready, _, _ = select.select([self._from_browser], [], [], remaining)
            if not ready:
                return None
            chunk = os.read(self._from_browser, 1 << 20)
            if not chunk:
                raise CdpError(f"chromium closed the pipe (exit code {self.process.poll()})")
            self._buffer += chunk
        raw, _, self._buffer = self._buffer.partition(b"\0")
        message: dict[str, Any] = json.loads(raw)
        return message

    def call(
        self,
        method: str,
        params: dict[str, Any] | None = None,
        *,
        browser: bool = False,
        timeout_s: float = 60.0,
    ) -> dict[str, Any]:
        """Send ``method`` (to the page unless ``browser``) and return its ``result``."""
        self._next_id += 1
        message: dict[str, Any] = {"id": self._next_id, "method": method, "params": params or {}}
        if not browser and self.session_id is not None:
            message["sessionId"] = self.session_id
        self._send(message)
        deadline = time.monotonic() + timeout_s
        while True:
            reply = self._receive(max(0.0, deadline - time.monotonic()))
            if reply is None:
                raise CdpError(f"{method}: no reply within {timeout_s:.0f} s")
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise CdpError(f"{method}: {reply['error']}")
                result: dict[str, Any] = reply.get("result", {})
                return result
            self.events.append(reply)

    def navigate(self, url: str, *, timeout_s: float = 60.0) -> None:
        """Open ``url`` and wait for its load event."""
        self.events.clear()
        self.call("Page.navigate", {"url": url})
        deadline = time.monotonic() + timeout_s
        while not any(e.get("method") == "Page.loadEventFired" for e in self.events):
            message = self._receive(max(0.0, deadline - time.monotonic()))
            if message is None:
                raise CdpError(f"{url}: no load event within {timeout_s:.0f} s")
            self.events.append(message)

    def screenshot(self, path: Path, *, timeout_s: float = 180.0) -> Path:
        """A PNG of the page, written to ``path`` (a software-rendered frame can take long)."""
        data = self.call("Page.captureScreenshot", {"format": "png"}, timeout_s=timeout_s)["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self) -> None:
        with contextlib.suppress(CdpError, OSError):
            self._send({"id": 0, "method": "Browser.close"})
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        for fd in (self._to_browser, self._from_browser):
            with contextlib.suppress(OSError):
                os.close(fd)
        shutil.rmtree(self._profile, ignore_errors=True)
