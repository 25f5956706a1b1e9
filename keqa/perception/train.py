"""Training the segmentation network on frames the simulator renders from the training rooms.

    keqa train segmentation [--frames N] [--epochs E] [--seed S] [--size W]

Frames come from ``keqa.perception.frames`` (training FloorPlans only, seeded poses, cached under
keqa's home). The loss is cross-entropy over background + the categories, weighted by the inverse
square root of each class's pixel share (so the floor and the counters do not drown the small
objects), at the network's half resolution; frames are flipped left-right at random.
"""

from __future__ import annotations

import time

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from keqa.errors import BadInput
from keqa.perception.base import categories
from keqa.perception.frames import FrameSet, training_frames
from keqa.perception.segnet import Checkpoint, SegNet, check_size, prepare, resize_labels

DEFAULT_FRAMES = 2400
DEFAULT_EPOCHS = 4
DEFAULT_SIZE = 96
BATCH = 16
MAX_WEIGHT = 10.0


def command(frames: int, epochs: int, seed: int, size: int) -> str:
    return f"keqa train segmentation --frames {frames} --epochs {epochs} --seed {seed} --size {size}"


def class_weights(labels: np.ndarray, classes: int) -> torch.Tensor:
    """Per class (0 = background): 1 / sqrt(pixel share), normalised to a pixel-weighted mean of 1."""
    counts = np.bincount((labels.astype(np.int64) + 1).ravel(), minlength=classes).astype(np.float64)
    share = counts / counts.sum()
    w = np.where(counts > 0, 1.0 / np.sqrt(np.maximum(share, 1e-12)), 0.0)
    w /= (w * share).sum()
    return torch.tensor(np.minimum(w, MAX_WEIGHT), dtype=torch.float32)


def train(conn, frames: int = DEFAULT_FRAMES, epochs: int = DEFAULT_EPOCHS, seed: int = 0, size: int = DEFAULT_SIZE,
          cache: bool = True, progress: bool = True) -> Checkpoint:
    size = check_size(size)
    if epochs < 1:
        raise BadInput(f"--epochs {epochs}: give at least 1")
    t0, cpu0 = time.perf_counter(), time.process_time()
    data = training_frames(conn, frames, seed, size, cache=cache, progress=progress)
    rendered = time.perf_counter() - t0
    checkpoint = train_on(data, epochs, seed, size, progress)
    checkpoint.made.update({"command": command(frames, epochs, seed, size), "frames": frames,
                            "rooms": len(set(data.rooms)), "split": "train",
                            "render_seconds": round(rendered, 1),
                            "seconds": round(time.perf_counter() - t0, 1),
                            # CPU time of all threads: on a shared machine, wall time says little
                            "cpu_seconds": round(time.process_time() - cpu0, 1)})
    return checkpoint


def train_on(data: FrameSet, epochs: int, seed: int = 0, size: int = DEFAULT_SIZE, progress: bool = True) -> Checkpoint:
    """Train on these frames; the same frames and seed give the same weights (on one machine)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    cats = categories()
    classes = len(cats) + 1
    model = SegNet(classes, size=size)
    weights = class_weights(data.labels, classes)
    # Targets at the network's output resolution (half the input's): the label at each cell's centre.
    targets = torch.from_numpy(resize_labels(data.labels, size // 2).astype(np.int64) + 1)
    n = len(data)
    steps = epochs * -(-n // BATCH)
    optimiser = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=1e-4)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, max_lr=3e-3, total_steps=steps, pct_start=0.15)
    t0 = time.perf_counter()
    model.train()
    loss_mean = float("nan")
    for epoch in range(epochs):
        order = rng.permutation(n)
        bar = tqdm(range(0, n, BATCH), desc=f"segmentation epoch {epoch + 1}/{epochs}", unit=" batches",
                   disable=not progress)
        total = 0.0
        for k, start in enumerate(bar):
            idx = np.sort(order[start:start + BATCH])
            # made per batch from the uint8 frames: a float copy of them all would be 4x their size
            x, y = prepare(data.rgb[idx], data.depth[idx].astype(np.float32), size), targets[idx]
            flip = torch.from_numpy(rng.random(len(idx)) < 0.5)
            x[flip], y[flip] = x[flip].flip(-1), y[flip].flip(-1)
            loss = F.cross_entropy(model(x), y, weight=weights)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
            total += loss.item()
            loss_mean = total / (k + 1)
            bar.set_postfix(loss=f"{loss_mean:.3f}")
        bar.close()
    model.eval()
    made = {"seed": seed, "epochs": epochs, "size": size, "batch_size": BATCH, "train_frames": n,
            "final_loss": round(loss_mean, 4), "train_seconds": round(time.perf_counter() - t0, 1),
            "threads": torch.get_num_threads(), "torch": str(torch.__version__)}
    return Checkpoint(model, cats, made)
