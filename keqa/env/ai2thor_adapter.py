"""``--env ai2thor``: the real AI2-THOR behind the interface of keqa's simulator.

ai2thor's Controller downloads its Unity build when it starts, so it runs only where a user has
installed ai2thor with a build (and a display or CloudRendering). Where it is not importable, or
cannot start, this says so in one KeqaError naming how to install it.

A keqa room 'FloorPlanN_vK' is ai2thor's scene 'FloorPlanN' with the rearrangement episode K's
starting poses and openness applied and the agent at the episode's start. The copies keqa's
quantity randomisation added are not in ai2thor's scene (it cannot duplicate objects), so the
two simulators' rooms agree on the default objects and their poses, not on the added ones.
"""

from __future__ import annotations

from keqa.env.controller import ACTIONS
from keqa.errors import BadInput, KeqaError
from keqa.scenes import thor

INSTALL_HINT = ("pip install ai2thor==5.0.0 on a machine that can download its Unity build "
                "(Linux with an X display or CloudRendering); or use --env keqa, the built-in simulator")
POSE_ACTIONS = ("Teleport", "TeleportFull")


class AI2ThorController:
    """The real ``ai2thor.controller.Controller`` for a keqa room, with keqa's error rules:
    unknown actions and impossible teleports raise BadInput, other failures are events."""

    def __init__(self, scene: str = "FloorPlan28_v3", **kwargs):
        try:
            from ai2thor.controller import Controller
        except ImportError:
            raise KeqaError("--env ai2thor needs the ai2thor package, which is not installed",
                            hint=INSTALL_HINT) from None
        floorplan, variant = thor.parse_room_id(scene)
        kwargs.pop("database_url", None)
        try:
            self._controller = Controller(scene=thor.layout_id(floorplan), **kwargs)
        except Exception as err:  # its build download, Unity start-up or display: all one message
            raise KeqaError(f"ai2thor could not start: {type(err).__name__}: {err}", hint=INSTALL_HINT) from None
        self.scene = scene
        self._arrange(floorplan, variant)

    def _arrange(self, floorplan: int, variant: int) -> None:
        episode = thor.episode(floorplan, variant)
        self._controller.step(action="SetObjectPoses", objectPoses=[
            {"objectName": p["name"], "position": p["position"], "rotation": p["rotation"]}
            for p in episode["starting_poses"]])
        for d in episode["openable_data"]:
            self._controller.step(action="OpenObject", objectId=d["objectId"], openness=d["start_openness"],
                                  forceAction=True)
        agent = episode["agent_position"]
        self.step(action="TeleportFull", x=agent["x"], y=agent["y"], z=agent["z"],
                  rotation={"x": 0, "y": episode["agent_rotation"], "z": 0}, horizon=0, standing=True)

    @property
    def last_event(self):
        return self._controller.last_event

    def step(self, action: str | dict | None = None, **kwargs):
        name = action.get("action") if isinstance(action, dict) else action
        if name not in ACTIONS:
            raise BadInput(f"unknown action {name!r}", hint="actions: " + ", ".join(ACTIONS))
        event = self._controller.step(action, **kwargs)
        if name in POSE_ACTIONS and not event.metadata["lastActionSuccess"]:
            raise BadInput(f"{name} failed: {event.metadata['errorMessage']}",
                           hint="GetReachablePositions lists where an agent can stand")
        return event

    def reset(self, scene: str | None = None, **kwargs):
        scene = scene or self.scene
        floorplan, variant = thor.parse_room_id(scene)
        self._controller.reset(scene=thor.layout_id(floorplan), **kwargs)
        self.scene = scene
        self._arrange(floorplan, variant)
        return self.last_event

    def stop(self) -> None:
        self._controller.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
