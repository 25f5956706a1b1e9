"""Perception: per-pixel category labels and scores from a simulator event (``perceive``), and
their back-projection into the voxels of a memory run (``fusion``).

One interface for every mode: ``make_perception(mode, **flags).perceive(event) -> Percept``.
Memory never sees object ids: it clusters labelled voxels into objects itself.
"""

from keqa.perception.base import MODES, Percept, Perception, categories, make_perception, register

__all__ = ["MODES", "Percept", "Perception", "categories", "make_perception", "register"]
