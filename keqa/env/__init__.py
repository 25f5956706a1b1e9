"""The embodied simulator: AI2-THOR's rooms rendered by raycasting, behind the part of
ai2thor's Controller API that keqa uses; the real ai2thor behind the same interface where a user
has it. ``keqa.env.camera`` is the camera contract; ``make_controller`` is how keqa gets one."""

from __future__ import annotations

from keqa.errors import BadInput

ENVS = ("keqa", "ai2thor")


def make_controller(env: str = "keqa", scene: str = "FloorPlan28_v3", **kwargs):
    """A Controller for ``scene``: keqa's simulator, or (``env='ai2thor'``) the real AI2-THOR.

    Keyword arguments are ai2thor's Controller arguments (width, height, fieldOfView, gridSize,
    agentCount, renderDepthImage, renderInstanceSegmentation ...).
    """
    if env == "keqa":
        from keqa.env.controller import Controller

        return Controller(scene=scene, **kwargs)
    if env == "ai2thor":
        from keqa.env.ai2thor_adapter import AI2ThorController

        return AI2ThorController(scene=scene, **kwargs)
    raise BadInput(f"unknown environment {env!r}", hint="--env keqa (built in) or --env ai2thor (needs ai2thor)")
