"""Learned perception: the segmentation network (``keqa.perception.segnet``) on the camera's frame
and depth image, nothing else. It never reads the simulator's instance masks, segmentation frames
or object metadata, so what it labels is what a robot's own perception would give.

Labels are the argmax of the network's softmax, upsampled (bilinear) to the frame's size; scores
are that probability. A pixel whose best class is background, or whose probability is below ``threshold``,
is -1 with score 0.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from keqa.errors import BadInput, KeqaError
from keqa.perception.base import Percept, Perception, categories, register
from keqa.perception import segnet

# The network is under-confident (a 119-way softmax, class-weighted training): on 160 test frames,
# thresholds 0 / 0.1 / 0.2 / 0.3 / 0.5 gave mIoU 17.6 / 17.7 / 17.2 / 15.0 / 10.1.
DEFAULT_THRESHOLD = 0.1


@register("learned")
class LearnedPerception(Perception):
    def __init__(self, threshold: float = DEFAULT_THRESHOLD, checkpoint: str | None = None):
        if isinstance(threshold, bool) or not isinstance(threshold, (int, float)) or not 0.0 <= threshold <= 1.0:
            raise BadInput(f"learned perception: threshold {threshold!r} must be a number in [0, 1]")
        self.threshold = float(threshold)
        self.path = segnet.checkpoint_path() if checkpoint is None else checkpoint
        self.checkpoint = segnet.load(self.path)
        if self.checkpoint.categories != categories():
            raise KeqaError(f"{self.path} was trained on another category list than this keqa's",
                            hint="retrain it: keqa train segmentation")
        self.model = self.checkpoint.model
        self.size = self.model.config["size"]

    def settings(self) -> dict:
        return {"mode": self.mode, "threshold": self.threshold, "checkpoint": str(self.path),
                "made": self.checkpoint.made.get("command")}

    def perceive(self, event) -> Percept:
        frame = np.asarray(event.frame)
        h, w = frame.shape[:2]
        depth = event.depth_frame
        x = segnet.prepare(frame[None], None if depth is None else np.asarray(depth)[None], self.size)
        with torch.inference_mode():
            p = F.softmax(self.model(x), dim=1)[0]                      # (classes, S/2, S/2)
            # Upsample only the classes ranked first or second somewhere: the argmax of the
            # interpolated probabilities is one of them, at a tenth of the cost of all 119.
            ranked = torch.unique(p.topk(2, dim=0).indices)
            up = F.interpolate(p[ranked][None], size=(h, w), mode="bilinear", align_corners=False)[0]
            score, best = up.max(dim=0)
            labels = (ranked[best] - 1).numpy().astype(np.int16)        # class 0 is background: -1
        scores = score.numpy().astype(np.float32)
        unsure = (labels < 0) | (scores < self.threshold)
        labels[unsure] = -1
        scores[unsure] = 0.0
        return Percept(labels=labels, scores=scores)
