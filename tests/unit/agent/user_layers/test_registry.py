from __future__ import annotations

from importlib.metadata import EntryPoint
from typing import ClassVar

import pytest

from zenfleet_agent.user_layers.contract import (
    LayerContext,
    MotionRequest,
    UserLayer,
    combine,
)
from zenfleet_agent.user_layers.follow import Follow
from zenfleet_agent.user_layers.gripper import Gripper
from zenfleet_agent.user_layers.registry import (
    ENTRY_POINT_GROUP,
    LayerLoadError,
    LayerRegistry,
    discover,
    resolve,
)


class OtherGripper(UserLayer):
    name: ClassVar[str] = "gripper"


class BadName(UserLayer):
    name: ClassVar[str] = "Bad Name"


def _ep(name: str, value: str) -> EntryPoint:
    return EntryPoint(name=name, value=value, group=ENTRY_POINT_GROUP)


def test_the_built_ins_are_registered_through_the_installed_entry_points() -> None:
    registry = discover()
    assert {"gripper", "patrol", "follow"} <= set(registry.names())
    assert registry.get("gripper") is Gripper and registry.get("follow") is Follow


def test_the_registry_rejects_duplicates_and_bad_names() -> None:
    registry = LayerRegistry()
    registry.register(Gripper, origin="a")
    registry.register(Gripper, origin="b")  # the same class again is not a clash
    with pytest.raises(LayerLoadError, match="'gripper' of c is already taken by a"):
        registry.register(OtherGripper, origin="c")
    with pytest.raises(LayerLoadError, match="must be a lower-case word"):
        registry.register(BadName, origin="d")
    with pytest.raises(LayerLoadError, match="not a UserLayer subclass"):
        registry.register(int, origin="e")  # type: ignore[arg-type]
    with pytest.raises(LayerLoadError, match=r"unknown layer 'x' \(registered: gripper"):
        registry.get("x")


def test_discover_refuses_clashing_broken_and_misnamed_entry_points() -> None:
    gripper = _ep("gripper", "zenfleet_agent.user_layers.gripper:Gripper")
    assert discover([gripper, gripper]).names() == ("gripper",)  # one dist seen twice
    clash = _ep("gripper", f"{__name__}:OtherGripper")
    with pytest.raises(LayerLoadError, match="already taken"):
        discover([gripper, clash])
    with pytest.raises(LayerLoadError, match="cannot load: ModuleNotFoundError"):
        discover([_ep("ghost", "no_such_module_q:X")])
    with pytest.raises(LayerLoadError, match="class name attribute is 'gripper', not 'grab'"):
        discover([_ep("grab", "zenfleet_agent.user_layers.gripper:Gripper")])


def test_resolve_by_name_and_by_import_path_with_configs() -> None:
    registry = discover([_ep("gripper", "zenfleet_agent.user_layers.gripper:Gripper")])
    specs = resolve(
        ["gripper", 'zenfleet_agent.user_layers.patrol:Patrol={"waypoints": [[1, 2]]}'], registry
    )
    assert [s.cls.name for s in specs] == ["gripper", "patrol"]
    assert specs[0].config is None and specs[1].config == {"waypoints": [[1, 2]]}
    assert "patrol" in registry.names()  # an imported class joins the registry
    with pytest.raises(LayerLoadError, match="already taken"):
        resolve([f"{__name__}:OtherGripper"], registry)
    with pytest.raises(LayerLoadError, match="given twice"):
        resolve(["gripper", "zenfleet_agent.user_layers.gripper:Gripper"], registry)
    with pytest.raises(LayerLoadError, match="expected module:Class"):
        resolve([":X"], registry)


def test_combine_and_request_checks() -> None:
    low = MotionRequest(goal=(1.0, 1.0), speed_scale=0.5, reason="low")
    high = MotionRequest(hold=True, speed_scale=0.8)
    both = combine(low, high)
    assert both == MotionRequest(goal=(1.0, 1.0), hold=True, speed_scale=0.5, reason="low")
    assert combine(low, MotionRequest(goal=(2.0, 2.0))).goal == (2.0, 2.0)
    with pytest.raises(ValueError, match="speed_scale"):
        MotionRequest(speed_scale=1.5)
    with pytest.raises(ValueError, match="finite"):
        MotionRequest(goal=(float("nan"), 0.0))


def test_the_context_checks_kinds_subjects_and_data() -> None:
    logged: list[tuple[str, dict[str, object]]] = []
    sent: list[object] = []
    ctx = LayerContext("demo", log=lambda k, d: logged.append((k, d)), send=sent.append)
    ctx.log("seen", {"n": 1})
    assert logged == [("demo.seen", {"n": 1})]
    with pytest.raises(ValueError, match="use a lower-case word"):
        ctx.log("Bad Kind", {})
    with pytest.raises(ValueError, match=r"demo\.x"):
        ctx.log("x", {"v": float("inf")})
    ctx.send("a2", "a/b", {"k": [1, 2]})
    assert len(sent) == 1
    for subject in ("", "a//b", "*", "a/**", "@x"):
        with pytest.raises(ValueError, match="invalid message subject"):
            ctx.send("a2", subject, {})
