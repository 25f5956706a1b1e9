"""Reading the real AI2-THOR (iTHOR) data: the 120 default FloorPlans, their 50 re-randomised
layouts each (rearrangement 2022), and the simulator's facts about object types.

Names follow the data: a FloorPlan is ``FloorPlanN``, a room (a FloorPlan's variant K, built from
its episode K) is ``FloorPlanN_vK``. Each file is read once per process.
"""

from __future__ import annotations

import gzip
import json
import re
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from keqa.data.sources import data_file
from keqa.errors import BadInput
from keqa.scenes.geometry import bounds, object_frame_box

ROOM_TYPE_BASES = {0: "kitchen", 200: "living_room", 300: "bedroom", 400: "bathroom"}
ROOM_TYPES = tuple(ROOM_TYPE_BASES.values())
FLOORPLANS = tuple(base + i for base in ROOM_TYPE_BASES for i in range(1, 31))
VARIANTS = 50
TRAIN_FLOORPLANS = 25   # of each room type: 1-25 train, 26-30 test (the paper's 25/5 split)
EPISODE_SPLITS = ("train", "val", "test")

# Receptacle types that neither of the simulator's in/on lists names, by what they are: things
# put into them are 'in' (a mug holds pens, a toaster bread, a safe what is locked in it), things
# put onto them are 'on'.
RECEPTACLE_SUPPLEMENT = {
    "CoffeeMachine": "in", "Mug": "in", "Safe": "in", "SinkBasin": "in", "Toaster": "in",
    "Bed": "on", "Chair": "on", "DogBed": "on", "Footstool": "on", "HandTowelHolder": "on",
    "ShelvingUnit": "on", "Stool": "on", "Toilet": "on", "ToiletPaperHanger": "on", "TowelHolder": "on",
}
SUPPLEMENT_SOURCE = {"in": "keqa supplement: a container, objects go in it",
                     "on": "keqa supplement: a surface, objects go on it"}
RECEPTACLE_LISTS = (("InReceptacles", "in"), ("InReceptaclesThatOnlyCheckBottomFourCorners", "in"),
                    ("OnReceptacles", "on"))
# Walls, floor and ceiling take no part in relations; the data has the floor as its only one.
STRUCTURAL = ("Floor",)


@dataclass
class SceneObject:
    object_id: str
    category: str
    name: str
    box: np.ndarray                 # (2, 3): the axis-aligned box's low and high corners (x, y up, z)
    position: np.ndarray            # the pivot
    rotation: np.ndarray            # Unity Euler angles, degrees
    pickupable: bool
    placement: str = "default"      # 'default' | 'moved' | 'added'
    local: np.ndarray | None = None  # (8, 3) corners of a box round it in its own frame (pickupables)


def layout_id(floorplan: int) -> str:
    return f"FloorPlan{floorplan}"


def room_id(floorplan: int, variant: int) -> str:
    return f"FloorPlan{floorplan}_v{variant}"


def room_type(floorplan: int) -> str:
    return ROOM_TYPE_BASES[floorplan // 100 * 100]


def split(floorplan: int) -> str:
    return "train" if floorplan % 100 <= TRAIN_FLOORPLANS else "test"


def parse_floorplan(text: str | int) -> int:
    """28, '28' or 'FloorPlan28' -> 28; anything else is a BadInput."""
    m = re.fullmatch(r"(?:FloorPlan)?(\d+)", str(text).strip(), flags=re.IGNORECASE)
    if not m or int(m.group(1)) not in FLOORPLANS:
        raise BadInput(f"unknown FloorPlan {text!r}",
                       hint="iTHOR has FloorPlan1-30 (kitchens), 201-230 (living rooms), 301-330 (bedrooms), "
                            "401-430 (bathrooms)")
    return int(m.group(1))


def parse_room_id(text: str) -> tuple[int, int]:
    """'FloorPlan28_v3' -> (28, 3); anything else is a BadInput."""
    m = re.fullmatch(r"FloorPlan(\d+)_v(\d+)", text.strip())
    if not m or int(m.group(1)) not in FLOORPLANS or int(m.group(2)) >= VARIANTS:
        raise BadInput(f"unknown room {text!r}",
                       hint=f"room ids look like FloorPlan28_v3: a FloorPlan and a variant 0-{VARIANTS - 1}")
    return int(m.group(1)), int(m.group(2))


def _json(relative: str):
    path = data_file(relative)
    with (gzip.open(path, "rt", encoding="utf-8") if path.suffix == ".gz" else open(path, encoding="utf-8")) as f:
        return json.load(f)


@lru_cache(maxsize=None)
def scene_metadata() -> dict[str, list[dict]]:
    """{'FloorPlanN': the default scene's object metadata}."""
    return _json("ai2thor/ithor_scene_metadata.json.gz")


@lru_cache(maxsize=None)
def episodes() -> dict[str, list[dict]]:
    """{'FloorPlanN': its 50 rearrangement episodes}, the three files of the 2022 data together."""
    out = {}
    for name in EPISODE_SPLITS:
        out.update(_json(f"ai2thor/rearrange2022_{name}.json.gz"))
    return out


@lru_cache(maxsize=None)
def restrictions() -> dict:
    return _json("ai2thor/ai2thor_receptacle_restrictions.json")


@lru_cache(maxsize=None)
def type_summary() -> dict[str, dict]:
    return _json("ai2thor/ithor_object_types_summary.json")["types"]


def _vector(d: dict) -> np.ndarray:
    return np.array([d["x"], d["y"], d["z"]], dtype=float)


@lru_cache(maxsize=None)
def default_objects(floorplan: int) -> tuple[SceneObject, ...]:
    """The objects of the FloorPlan's default scene, boxes as the simulator reported them."""
    out = []
    for o in scene_metadata()[layout_id(floorplan)]:
        box = bounds(np.array(o["axisAlignedBoundingBox"]["cornerPoints"], dtype=float))
        position, rotation = _vector(o["position"]), _vector(o["rotation"])
        oobb = o["objectOrientedBoundingBox"]
        local = object_frame_box(np.array(oobb["cornerPoints"], dtype=float), box, position, rotation) \
            if oobb else None
        out.append(SceneObject(o["objectId"], o["objectType"], o["name"], box, position, rotation,
                               bool(o["pickupable"]), local=local))
    return tuple(out)


def metadata_parents(floorplan: int) -> dict[str, list[str]]:
    """The simulator's parent receptacles of each object of the default scene."""
    return {o["objectId"]: o["parentReceptacles"] or [] for o in scene_metadata()[layout_id(floorplan)]}


def episode(floorplan: int, variant: int) -> dict:
    return episodes()[layout_id(floorplan)][variant]


@lru_cache(maxsize=None)
def receptacle_kinds() -> dict[str, tuple[str, str]]:
    """{receptacle type: (kind 'in' | 'on', which list says so)} for every receptacle type in the data.

    From the simulator's InReceptacles, InReceptaclesThatOnlyCheckBottomFourCorners and
    OnReceptacles, then RECEPTACLE_SUPPLEMENT for the receptacle types none of them names.
    """
    lists = restrictions()
    kinds: dict[str, tuple[str, str]] = {}
    for name, kind in RECEPTACLE_LISTS:
        for category in lists[name]:
            kinds.setdefault(category, (kind, name))
    seen = set(type_summary())
    receptacles = {o["objectType"] for objs in scene_metadata().values() for o in objs if o["receptacle"]}
    receptacles |= {c for allowed in lists["PlacementRestrictions"].values() for c in allowed} & seen
    for category in sorted(receptacles - set(kinds)):
        if category not in RECEPTACLE_SUPPLEMENT:
            raise ValueError(f"receptacle type {category} has no in/on kind: add it to RECEPTACLE_SUPPLEMENT")
        kind = RECEPTACLE_SUPPLEMENT[category]
        kinds[category] = (kind, SUPPLEMENT_SOURCE[kind])
    return {c: k for c, k in kinds.items() if c in seen}


@lru_cache(maxsize=None)
def allowed_receptacles() -> dict[str, frozenset[str]]:
    """{pickupable type: receptacle types it may be put in or on}.

    The simulator's PlacementRestrictions; a pickupable type it does not list (ScrubBrush,
    Footstool) may go where the default scenes have it.
    """
    placement = restrictions()["PlacementRestrictions"]
    out = {}
    for category, info in type_summary().items():
        if not info["properties"]["pickupable"]:
            continue
        allowed = placement.get(category) or list(info["default_parent_receptacle_types"])
        out[category] = frozenset(allowed)
    return out


@lru_cache(maxsize=None)
def room_type_floorplans() -> dict[tuple[str, str], int]:
    """{(category, room type): in how many of the room type's 30 default FloorPlans it occurs}."""
    return {(category, rt): n for category, info in type_summary().items()
            for rt, n in info["num_floorplans"].items() if n > 0}
