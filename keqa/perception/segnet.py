"""The learned segmentation network: a compact U-Net on RGB-D, and its checkpoints.

The network sees the frame (RGB) and the depth sensor's image, both area-resized to ``size`` x
``size``, and predicts at half that resolution one logit per class: class 0 is background (walls,
ceiling, anything of no object category), class k + 1 is ``categories()[k]``. Half resolution
keeps training on two CPU cores affordable (the 119-way loss at full resolution doubles a step's
cost); the learned mode upsamples the probabilities to the frame's own size.

A checkpoint holds the configuration, the weights (fp16 on disk), the category list it was trained
on and how it was made (the command, seed, frames, wall time), so ``load`` rebuilds it alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from keqa.errors import BadInput, KeqaError
from keqa.paths import keqa_home

SHIPPED = Path(__file__).parent / "checkpoints"   # the trained network that comes with the package
NAME = "segmentation.pt"
DEPTH_SCALE = 5.0      # metres: depth enters the network as depth / this, clipped to [0, 2]
CHANNELS = (24, 48, 96, 160)
STRIDE = 2 ** len(CHANNELS)   # the input size must divide by this (four stride-2 stages)


def trained_path() -> Path:
    """Where ``keqa train segmentation`` writes the network: under keqa's home."""
    return keqa_home() / "models" / NAME


def checkpoint_path() -> Path:
    """The network keqa uses: the user's own trained one if there is one, else the shipped one."""
    own = trained_path()
    return own if own.is_file() else SHIPPED / NAME


def check_size(size: int) -> int:
    if not (32 <= size <= 512) or size % STRIDE:
        raise BadInput(f"network input size {size} is not usable",
                       hint=f"a multiple of {STRIDE} between 32 and 512, e.g. 128")
    return int(size)


def _conv(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class SegNet(nn.Module):
    """Encoder of four stride-2 stages (two 3x3 convolutions each), decoder of one 3x3
    convolution per stage over the upsampled features and the skip, a 1x1 head at stride 2."""

    def __init__(self, classes: int, in_channels: int = 4, channels=CHANNELS, size: int = 96):
        super().__init__()
        self.config = {"classes": classes, "in_channels": in_channels, "channels": list(channels), "size": size}
        ch = list(channels)
        self.encoder = nn.ModuleList(
            nn.Sequential(_conv(ch[k - 1] if k else in_channels, ch[k], 2), _conv(ch[k], ch[k])) for k in range(len(ch)))
        self.decoder = nn.ModuleList(_conv(ch[k] + ch[k - 1], ch[k - 1]) for k in range(len(ch) - 1, 0, -1))
        self.head = nn.Conv2d(ch[0], classes, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for stage in self.encoder:
            x = stage(x)
            skips.append(x)
        x = skips.pop()
        for stage in self.decoder:
            skip = skips.pop()
            x = stage(torch.cat([F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False), skip], 1))
        return self.head(x)


def prepare(rgb: np.ndarray, depth: np.ndarray | None, size: int) -> torch.Tensor:
    """(N, H, W, 3) uint8 frames and (N, H, W) depths in metres → the network's (N, 4, size, size)
    input, area-resized (an average over each output pixel's footprint: the antialiasing that
    the training frames, rendered at twice the size, get the same way)."""
    rgb = torch.from_numpy(np.ascontiguousarray(rgb)).permute(0, 3, 1, 2).float() / 255.0
    if depth is None:
        raise KeqaError("learned perception reads the depth sensor, and this event has no depth_frame",
                        hint="make the controller with renderDepthImage=True")
    d = torch.from_numpy(np.nan_to_num(np.asarray(depth, dtype=np.float32), nan=0.0, posinf=0.0))
    d = (d / DEPTH_SCALE).clamp(0.0, 2.0).unsqueeze(1)
    x = torch.cat([rgb, d], 1)
    if x.shape[-2:] != (size, size):
        x = F.adaptive_avg_pool2d(x, (size, size))
    return x


def resize_labels(labels: np.ndarray, size: int) -> np.ndarray:
    """(N, H, W) labels → (N, size, size): each output pixel takes the label at its centre (labels
    cannot be averaged; torch's nearest takes the top-left corner, a shift of half a block)."""
    h, w = labels.shape[-2:]
    rows = ((np.arange(size) + 0.5) * h / size).astype(np.int64)
    cols = ((np.arange(size) + 0.5) * w / size).astype(np.int64)
    return labels[:, rows[:, None], cols[None, :]]


@dataclass
class Checkpoint:
    model: SegNet
    categories: tuple[str, ...]
    made: dict = field(default_factory=dict)

    def save(self, path: Path) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        # Half precision on disk: half the size, and the shipped weights are the ones measured.
        state = {k: v.half() if v.is_floating_point() else v for k, v in self.model.state_dict().items()}
        torch.save({"kind": "segmentation", "config": self.model.config, "state": state,
                    "categories": list(self.categories), "made": self.made}, path)
        return path


def load(path: Path | None = None) -> Checkpoint:
    path = Path(path) if path is not None else checkpoint_path()
    if not path.is_file():
        raise BadInput(f"no trained segmentation network at {path}", hint="train one with `keqa train segmentation`")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
        if data.get("kind") != "segmentation":
            raise ValueError(f"it holds a {data.get('kind')!r} model")
        model = SegNet(**data["config"])
        model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in data["state"].items()})
    except Exception as err:  # a truncated or foreign file
        raise KeqaError(f"{path} is not a keqa segmentation checkpoint ({type(err).__name__}: {err})") from None
    model.eval()
    return Checkpoint(model, tuple(data["categories"]), data["made"])
