"""Assembling rooms: FloorPlan N's variant K is its default scene with episode K's starting poses
applied, then its quantities randomised; the agent starts where the episode puts it.

A room's randomness comes from its own generator, seeded by the global seed and the room id, so
the same seed gives the same rooms whichever rooms are built, in whatever order or process.
"""

from __future__ import annotations

import hashlib
import random
from dataclasses import dataclass

import numpy as np

from keqa.scenes import geometry, quantities, thor
from keqa.scenes.thor import SceneObject

DEFAULT_SEED = 0


@dataclass
class Room:
    room_id: str
    floorplan: int
    variant: int
    agent_position: np.ndarray
    agent_yaw: float
    objects: list[SceneObject]


def room_rng(seed: int, room_id: str) -> random.Random:
    digest = hashlib.sha256(f"keqa-rooms/{seed}/{room_id}".encode()).digest()
    return random.Random(int.from_bytes(digest[:8], "big"))


def build_room(floorplan: int, variant: int, seed: int = DEFAULT_SEED) -> Room:
    rid = thor.room_id(floorplan, variant)
    episode = thor.episode(floorplan, variant)
    objects = geometry.arranged(thor.default_objects(floorplan), episode["starting_poses"])
    agent = episode["agent_position"]
    agent = np.array([agent["x"], agent["y"], agent["z"]], dtype=float)
    objects = quantities.randomise(objects, floorplan, agent[[0, 2]], room_rng(seed, rid))
    return Room(rid, floorplan, variant, agent, float(episode["agent_rotation"]), objects)


def build_layout(floorplan: int, variants: int = thor.VARIANTS, seed: int = DEFAULT_SEED,
                 only: set[int] | None = None) -> list[Room]:
    """Variants 0..variants-1 of one FloorPlan (with ``only``, those of them); each room is seeded
    on its own, so a room is the same built alone or with its layout."""
    return [build_room(floorplan, v, seed) for v in range(variants) if only is None or v in only]
