"""Ground-truth perception: the simulator's instance segmentation, each instance labelled with its
object's category (score 1). Object ids stop here: memory clusters voxels into objects itself."""

from __future__ import annotations

import numpy as np

from keqa.perception.base import Percept, Perception, categories, register


@register("gt")
class GtPerception(Perception):
    def __init__(self):
        self._index = {c: i for i, c in enumerate(categories())}

    def perceive(self, event) -> Percept:
        depth = np.asarray(event.depth_frame)
        labels = np.full(depth.shape, -1, dtype=np.int16)
        instances = np.full(depth.shape, -1, dtype=np.int32)
        kinds = {o["objectId"]: o["objectType"] for o in event.metadata.get("objects", [])}
        for n, (object_id, mask) in enumerate(sorted((event.instance_masks or {}).items())):
            category = kinds.get(object_id) or object_id.split("|", 1)[0]  # ai2thor ids start with the type
            index = self._index.get(category)
            if index is not None:
                mask = np.asarray(mask, dtype=bool)
                labels[mask] = index
                instances[mask] = n       # a number for this frame only: no object id goes on
        return Percept(labels=labels, scores=(labels >= 0).astype(np.float32), instances=instances)
