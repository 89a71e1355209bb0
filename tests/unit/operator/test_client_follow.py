"""FleetClient(follow=False): a query-only client declares no fleet subscriptions."""

from __future__ import annotations

from typing import Any

import pytest

from zenfleet_operator.client import FleetClient
from zenfleet_protocol import keys


class _Handle:
    def __init__(self, log: list[str], what: str) -> None:
        self._log, self._what = log, what

    def undeclare(self) -> None:
        self._log.append(f"undeclare {self._what}")


class _Liveliness:
    def __init__(self, log: list[str]) -> None:
        self._log = log

    def declare_subscriber(self, key: str, *_: Any, **__: Any) -> _Handle:
        self._log.append(f"liveliness subscriber {key}")
        return _Handle(self._log, key)

    def declare_token(self, key: str) -> _Handle:
        self._log.append(f"token {key}")
        return _Handle(self._log, key)


class _Session:
    """Records what a client declares; the real session is exercised by the integration tests."""

    def __init__(self) -> None:
        self.log: list[str] = []

    def liveliness(self) -> _Liveliness:
        return _Liveliness(self.log)

    def declare_subscriber(self, key: str, *_: Any, **__: Any) -> _Handle:
        self.log.append(f"subscriber {key}")
        return _Handle(self.log, key)


@pytest.mark.parametrize("follow", [True, False])
def test_follow_decides_the_subscriptions_the_token_is_always_there(follow: bool) -> None:
    session = _Session()
    client = FleetClient(session, name="op", follow=follow)  # type: ignore[arg-type]
    declared = [entry for entry in session.log if "subscriber" in entry]
    assert f"token {keys.alive_operator('op')}" in session.log
    if follow:
        assert len(declared) == 3  # agents' liveliness, states, events
    else:
        assert declared == []
        assert client.poll() == []  # nothing to follow: no updates, and no error
    client.close()
    assert session.log.count(f"undeclare {keys.alive_operator('op')}") == 1
    assert len([e for e in session.log if e.startswith("undeclare")]) == len(declared) + 1
