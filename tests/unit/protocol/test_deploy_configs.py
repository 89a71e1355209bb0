"""The shipped json5 configs parse as Zenoh configs and say what they claim."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from zenfleet_protocol.bus import BusOptions, make_config

DEPLOY = Path(__file__).resolve().parents[3] / "deploy"


@pytest.mark.parametrize(("name", "mode"), [("router.json5", "router"), ("client.json5", "client")])
def test_deploy_config_parses(name: str, mode: str) -> None:
    config = make_config(BusOptions(zenoh_config=DEPLOY / name), mode="client")
    assert json.loads(config.get_json("mode")) == mode
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
