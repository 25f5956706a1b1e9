"""The embodied simulator: AI2-THOR's rooms rendered by raycasting, behind the part of
ai2thor's Controller API that keqa uses (``make_controller``); the real ai2thor behind the same
interface where a user has it. ``keqa.env.camera`` is the camera contract."""
