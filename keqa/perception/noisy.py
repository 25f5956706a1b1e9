"""Noisy perception: the ground-truth instances, corrupted at rates the flags set.

    make_perception('noisy', miss=0.1, false_label=0.05, erode=1, dilate=0, score_noise=0.1, seed=0)

Per frame and instance, independently: with probability ``miss`` the instance is not labelled at
all; else with probability ``false_label`` it is labelled as another category (``confusion='size'``:
one of the ``CONFUSABLE`` categories whose typical box volume is nearest its own, as a detector
mistakes a mug for a cup rather than for a bed; ``'random'``: any other category); its mask is
eroded by ``erode`` or bloated by ``dilate`` pixels (city-block). Bloated masks are painted far to
near, so a nearer object's bloat covers a farther one, as at real occlusion boundaries. Every
labelled pixel's score is 1 - |N(0, score_noise)|, clipped to [0, 1]. Instances keep their
per-frame numbers (as the gt mode's), over the corrupted masks: a noisy instance segmenter.

The draws are keyed by the seed, the frame (a hash of its depth image) and the object, so the same
seed and frame give the same output whatever was perceived before, and two views of one object
get independent noise, as two detector passes would.
"""

from __future__ import annotations

import hashlib
import zlib
from functools import lru_cache

import numpy as np
from scipy import ndimage

from keqa.errors import BadInput
from keqa.perception.base import Percept, Perception, categories, register

CONFUSABLE = 5          # a false label is one of this many categories nearest in size
CONFUSIONS = ("size", "random")
MAX_PIXELS = 20         # erosion / dilation beyond this is no longer a mask's edge
_CROSS = ndimage.generate_binary_structure(2, 1)


@lru_cache(maxsize=None)
def size_neighbours() -> tuple[tuple[int, ...], ...]:
    """Per category index: the CONFUSABLE others whose median box volume (the data's per-type
    sizes) is nearest on a log scale."""
    from keqa.scenes import thor

    summary = thor.type_summary()
    cats = categories()
    vol = np.array([np.log(np.prod([max(summary[c]["aabb_size_m"][a]["median"], 1e-3) for a in "xyz"]))
                    for c in cats])
    out = []
    for i in range(len(cats)):
        order = np.argsort(np.abs(vol - vol[i]), kind="stable")
        out.append(tuple(int(j) for j in order if j != i)[:CONFUSABLE])
    return tuple(out)


def _rate(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
        raise BadInput(f"noisy perception: {name}={value!r} must be a rate in [0, 1]")
    return float(value)


def _pixels(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value <= MAX_PIXELS:
        raise BadInput(f"noisy perception: {name}={value!r} must be a whole number of pixels, 0 to {MAX_PIXELS}")
    return int(value)


@register("noisy")
class NoisyPerception(Perception):
    def __init__(self, miss: float = 0.1, false_label: float = 0.05, erode: int = 1, dilate: int = 0,
                 score_noise: float = 0.1, confusion: str = "size", seed: int = 0):
        self.miss, self.false_label = _rate("miss", miss), _rate("false_label", false_label)
        self.erode, self.dilate = _pixels("erode", erode), _pixels("dilate", dilate)
        if self.erode and self.dilate:
            raise BadInput(f"noisy perception: erode={erode} and dilate={dilate}: a mask either shrinks or "
                           "bloats", hint="give one of them, the other 0")
        if isinstance(score_noise, bool) or not isinstance(score_noise, (int, float)) or not 0.0 <= score_noise <= 1.0:
            raise BadInput(f"noisy perception: score_noise={score_noise!r} must be a standard deviation in [0, 1]")
        self.score_noise = float(score_noise)
        if confusion not in CONFUSIONS:
            raise BadInput(f"noisy perception: confusion={confusion!r}", hint=f"one of {', '.join(CONFUSIONS)}")
        self.confusion = confusion
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise BadInput(f"noisy perception: seed={seed!r} must be a non-negative integer")
        self.seed = int(seed)
        self._cats = categories()
        self._index = {c: i for i, c in enumerate(self._cats)}

    def settings(self) -> dict:
        return {"mode": self.mode, "miss": self.miss, "false_label": self.false_label, "erode": self.erode,
                "dilate": self.dilate, "score_noise": self.score_noise, "confusion": self.confusion,
                "seed": self.seed}

    def _confuse(self, index: int, rng: np.random.Generator) -> int:
        if self.confusion == "size":
            return int(rng.choice(size_neighbours()[index]))
        other = int(rng.integers(len(self._cats) - 1))
        return other + (other >= index)

    def _morph(self, mask: np.ndarray) -> np.ndarray:
        n = self.erode or self.dilate
        if not n:
            return mask
        rows, cols = np.nonzero(mask)
        h, w = mask.shape
        r0, r1 = max(rows.min() - n, 0), min(rows.max() + n + 1, h)   # work on the mask's box, padded
        c0, c1 = max(cols.min() - n, 0), min(cols.max() + n + 1, w)
        crop = mask[r0:r1, c0:c1]
        if self.erode:   # the frame's edge is not the object's: border_value=1 keeps a cut-off side
            crop = ndimage.binary_erosion(crop, _CROSS, iterations=n, border_value=1)
        else:
            crop = ndimage.binary_dilation(crop, _CROSS, iterations=n)
        out = np.zeros_like(mask)
        out[r0:r1, c0:c1] = crop
        return out

    def perceive(self, event) -> Percept:
        depth = np.asarray(event.depth_frame)
        frame_key = int.from_bytes(hashlib.blake2b(np.ascontiguousarray(depth).tobytes(), digest_size=8).digest(), "big")
        labels = np.full(depth.shape, -1, dtype=np.int16)
        kinds = {o["objectId"]: o["objectType"] for o in event.metadata.get("objects", [])}
        numbers = np.full(depth.shape, -1, dtype=np.int32)
        found = []
        # numbered as the gt mode numbers them, so that with every rate 0 the two agree exactly
        for n, (object_id, mask) in enumerate(sorted((event.instance_masks or {}).items())):
            category = kinds.get(object_id) or object_id.split("|", 1)[0]  # as the gt mode reads it
            index = self._index.get(category)
            if index is None:
                continue
            mask = np.asarray(mask, dtype=bool)
            if mask.any():
                found.append((float(depth[mask].mean()), object_id, n, index, mask))
        found.sort(key=lambda t: (-t[0], t[1]))          # far to near: nearer bloat wins
        for _, object_id, n, index, mask in found:
            rng = np.random.default_rng([self.seed, frame_key, zlib.crc32(object_id.encode())])
            if rng.random() < self.miss:
                continue
            if rng.random() < self.false_label:
                index = self._confuse(index, rng)
            mask = self._morph(mask)
            labels[mask] = index
            numbers[mask] = n
        labelled = labels >= 0
        scores = labelled.astype(np.float32)
        if self.score_noise:
            rng = np.random.default_rng([self.seed, frame_key])
            noise = np.abs(rng.normal(0.0, self.score_noise, size=depth.shape)).astype(np.float32)
            scores = np.where(labelled, np.clip(1.0 - noise, 0.0, 1.0), 0.0).astype(np.float32)
        return Percept(labels=labels, scores=scores, instances=numbers)
