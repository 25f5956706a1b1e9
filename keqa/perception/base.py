"""The perception interface and its registry.

A mode is a ``Perception`` subclass registered under a name; ``make_perception(name, **flags)``
builds one. Modes not written yet are listed so that asking for them says so plainly. A mode
module registers itself with ``@register('name')`` and is imported by the registry on demand
(``keqa/perception/<name>.py``), so adding ``noisy.py`` or ``learned.py`` needs no edit here.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from keqa.errors import BadInput, KeqaError

MODES = ("gt", "noisy", "learned")
_REGISTRY: dict[str, type[Perception]] = {}


@lru_cache(maxsize=None)
def categories() -> tuple[str, ...]:
    """The object categories labels index into: every type of the AI2-THOR data, sorted (the
    same list keqa.object_categories is filled from)."""
    from keqa.scenes import thor

    return tuple(sorted({o["objectType"] for objs in thor.scene_metadata().values() for o in objs}))


@dataclass
class Percept:
    """What a perception mode makes of one frame.

    ``labels`` (H, W) int16: an index into ``categories()``, or -1 where no object category is seen
    (walls, ceiling, sky, or a pixel the mode is unsure of); ``scores`` (H, W) float32 in [0, 1]:
    the mode's confidence in that label (0 where the label is -1). ``instances`` (H, W) int32, where a
    mode separates objects (an instance segmenter, the simulator's masks): which pixels belong to one
    object in this frame, -1 for none; the numbers mean nothing beyond the frame, so memory still
    clusters objects itself; it only learns where two objects of one category meet (a seam).
    """

    labels: np.ndarray
    scores: np.ndarray
    instances: np.ndarray | None = None

    def __post_init__(self):
        if self.labels.shape != self.scores.shape or self.labels.ndim != 2:
            raise ValueError(f"labels {self.labels.shape} and scores {self.scores.shape} must be one (H, W) shape")


class Perception:
    """Labels the pixels of a simulator event (ai2thor's Event: frame, depth_frame, the
    segmentation frames, instance_masks, metadata)."""

    mode: str = ""

    def perceive(self, event) -> Percept:
        raise NotImplementedError

    def settings(self) -> dict:
        """What a memory run records about the perception it was made with."""
        return {"mode": self.mode}


def register(name: str):
    def wrap(cls):
        cls.mode = name
        _REGISTRY[name] = cls
        return cls
    return wrap


def parse_flags(items: list[str] | None) -> dict:
    """``['miss=0.2', 'confusion=random']`` (the CLI's --perception-flag) as keyword arguments: a
    number where the value reads as one, else the text."""
    flags = {}
    for item in items or []:
        key, eq, value = item.partition("=")
        if not eq or not key.strip().isidentifier():
            raise BadInput(f"a perception flag is KEY=VALUE, not {item!r}", hint="e.g. --perception-flag miss=0.2")
        for kind in (int, float):
            try:
                flags[key.strip()] = kind(value)
                break
            except ValueError:
                continue
        else:
            flags[key.strip()] = value
    return flags


def make_perception(mode: str = "gt", **flags) -> Perception:
    if mode not in MODES:
        raise BadInput(f"unknown perception mode {mode!r}", hint=f"one of {', '.join(MODES)}")
    if mode not in _REGISTRY:
        try:
            importlib.import_module(f"keqa.perception.{mode}")
        except ModuleNotFoundError as e:
            if e.name != f"keqa.perception.{mode}":
                raise
    if mode not in _REGISTRY:
        raise KeqaError(f"perception mode {mode!r} is not available yet",
                        hint="only 'gt' (the simulator's segmentation) is implemented so far")
    try:
        return _REGISTRY[mode](**flags)
    except TypeError as e:
        raise BadInput(f"perception {mode!r}: {e}") from None
