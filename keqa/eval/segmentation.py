"""Measuring the perception modes against the simulator's segmentation, on test rooms.

    keqa eval segmentation [--rooms N] [--threads N] [--json]

Frames are rendered from rooms of the test FloorPlans (26-30 of each room type, which training
never sees), ``per_room`` seeded poses each (``keqa.perception.frames.views``), at ai2thor's
default 300 x 300. The reference is the gt mode's labels. Per mode: the IoU of every category that
appears in the reference, their mean (mIoU; background excluded, reported beside it), and pixel
accuracy over all pixels and over object pixels. A pixel a mode leaves unlabelled (-1) counts as
background. The learned mode is given only the frame and the depth image. Each mode's median
milliseconds a frame are timed on the threads torch has (``threads``: one for "one CPU core").
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from keqa.perception import categories, make_perception
from keqa.perception.frames import choose_rooms, views
from keqa.perception.gt import GtPerception

DEFAULT_ROOMS = 40
PER_ROOM = 8
SIZE = 300


def _scores(confusion: np.ndarray) -> dict:
    """IoU per class from a (classes, classes) confusion matrix (rows: reference, columns: predicted;
    class 0 = background)."""
    cats = categories()
    tp = np.diag(confusion).astype(np.float64)
    ref, pred = confusion.sum(axis=1), confusion.sum(axis=0)
    union = ref + pred - tp
    present = ref > 0
    iou = np.where(union > 0, tp / np.maximum(union, 1), 0.0)
    per = {cats[k - 1]: round(100 * float(iou[k]), 2) for k in np.flatnonzero(present) if k > 0}
    objects = present.copy()
    objects[0] = False
    total = confusion.sum()
    return {
        "miou": round(100 * float(iou[objects].mean()), 2) if objects.any() else 0.0,
        "background_iou": round(100 * float(iou[0]), 2),
        "pixel_accuracy": round(100 * float(tp.sum() / max(total, 1)), 2),
        "object_pixel_accuracy": round(100 * float(tp[1:].sum() / max(ref[1:].sum(), 1)), 2),
        "iou": per,
    }


def evaluate(conn, rooms: int = DEFAULT_ROOMS, per_room: int = PER_ROOM, seed: int = 0,
             modes: dict | None = None, progress: bool = True, threads: int | None = None) -> dict:
    """The report: frames, rooms, per-category pixel shares and, per mode, its scores. ``threads``:
    torch's intra-op threads while perceiving (default: as torch has them; restored after)."""
    import torch

    before = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        report = _measure(conn, rooms, per_room, seed, modes, progress)
        report["threads"] = torch.get_num_threads()
    finally:
        torch.set_num_threads(before)
    return report


def _measure(conn, rooms: int, per_room: int, seed: int, modes: dict | None, progress: bool) -> dict:
    modes = modes if modes is not None else {"learned": {}, "noisy": {}}
    perceivers = {name: make_perception(name, **flags) for name, flags in modes.items()}
    chosen = choose_rooms(conn, "test", rooms, seed)
    classes = len(categories()) + 1
    gt = GtPerception()
    confusion = {name: np.zeros((classes, classes), np.int64) for name in perceivers}
    seconds = {name: [] for name in perceivers}
    frames = 0
    for view in views(chosen, per_room, seed, SIZE, SIZE, progress, desc="test frames"):
        e = view.event
        ref = gt.perceive(e).labels.astype(np.int64).ravel() + 1
        for name, perceiver in perceivers.items():
            # the learned mode sees what a camera gives, nothing of the simulator's ground truth
            given = SimpleNamespace(frame=e.frame, depth_frame=e.depth_frame) if name == "learned" else e
            t0 = time.perf_counter()
            labels = perceiver.perceive(given).labels
            seconds[name].append(time.perf_counter() - t0)
            confusion[name] += np.bincount(ref * classes + labels.astype(np.int64).ravel() + 1,
                                           minlength=classes * classes).reshape(classes, classes)
        frames += 1
    any_conf = next(iter(confusion.values())) if confusion else np.zeros((classes, classes), np.int64)
    ref_pixels = any_conf.sum(axis=1)
    cats = categories()
    share = {cats[k - 1]: round(100 * float(ref_pixels[k] / max(ref_pixels.sum(), 1)), 3)
             for k in np.argsort(-ref_pixels, kind="stable") if k > 0 and ref_pixels[k] > 0}
    report = {"split": "test", "rooms": len(chosen), "frames": frames, "seed": seed, "size": f"{SIZE}x{SIZE}",
              "background_share": round(100 * float(ref_pixels[0] / max(ref_pixels.sum(), 1)), 2),
              "pixel_share": share, "modes": {}}
    for name, perceiver in perceivers.items():
        scores = _scores(confusion[name])
        scores["settings"] = perceiver.settings()
        scores["ms_per_frame_median"] = round(1000 * float(np.median(seconds[name])), 1) if seconds[name] else None
        report["modes"][name] = scores
    return report
