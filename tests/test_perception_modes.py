"""The noisy and learned perception modes on real rendered frames of real rooms, the segmentation
network's training (a tiny real run through the code keqa trains with) and its evaluation."""

from __future__ import annotations

import subprocess
from types import SimpleNamespace

import numpy as np
import psycopg
import pytest

from conftest import KEQA, load_rooms
from keqa.env import make_controller
from keqa.errors import BadInput, KeqaError
from keqa.perception import categories, make_perception
from keqa.perception import segnet
from keqa.perception.noisy import size_neighbours
from keqa.scenes import thor

TRAIN_ROOM, TEST_FLOORPLAN = "FloorPlan1_v0", 26     # a training kitchen, a test one


@pytest.fixture(scope="module")
def url(db_url):
    load_rooms(db_url, [1, TEST_FLOORPLAN], 1)
    return db_url


@pytest.fixture(scope="module")
def events(url):
    """Real frames of a kitchen at a small size (fast): the first four poses, of a spread over the
    reachable positions, that show at least four objects of a category."""
    c = make_controller("keqa", scene=TRAIN_ROOM, width=120, height=120)
    points = c.reachable_positions()
    y = c.last_event.metadata["agent"]["position"]["y"]
    cats = set(categories())
    out = []
    for k, i in enumerate(np.linspace(0, len(points) - 1, 24).round().astype(int)):
        e = c.step(action="Teleport", position={"x": float(points[i][0]), "y": y, "z": float(points[i][1])},
                   rotation={"x": 0, "y": 90.0 * k, "z": 0}, horizon=30.0)
        if sum(o.split("|")[0] in cats for o in e.instance_masks) >= 4:
            out.append(e)
        if len(out) == 4:
            break
    c.stop()
    assert len(out) == 4
    return out


def _clean(**flags):
    return make_perception("noisy", **{"miss": 0, "false_label": 0, "erode": 0, "dilate": 0, "score_noise": 0,
                                       **flags})


def test_noisy_with_every_rate_zero_is_gt(events):
    gt = make_perception("gt")
    for e in events:
        a, b = _clean().perceive(e), gt.perceive(e)
        assert np.array_equal(a.labels, b.labels) and np.array_equal(a.scores, b.scores)
        assert np.array_equal(a.instances, b.instances)
        assert (a.labels >= 0).sum() > 0


def test_noisy_miss_one_labels_nothing(events):
    p = _clean(miss=1.0, score_noise=0.2).perceive(events[0])
    assert (p.labels == -1).all() and (p.scores == 0).all()


def test_noisy_is_seeded_by_seed_and_frame(events):
    flags = dict(miss=0.3, false_label=0.3, erode=1, score_noise=0.1)
    for e in events:
        a = make_perception("noisy", seed=3, **flags).perceive(e)
        b = make_perception("noisy", seed=3, **flags)
        b.perceive(events[-1])                       # what was perceived before does not matter
        b = b.perceive(e)
        assert np.array_equal(a.labels, b.labels) and np.array_equal(a.scores, b.scores)
    differ = [not np.array_equal(make_perception("noisy", seed=3, **flags).perceive(e).labels,
                                 make_perception("noisy", seed=4, **flags).perceive(e).labels) for e in events]
    assert any(differ)


def test_noisy_scores_and_labels_in_range(events):
    p = make_perception("noisy").perceive(events[1])          # the defaults
    n = len(categories())
    assert p.labels.dtype == np.int16 and p.scores.dtype == np.float32
    assert p.labels.min() >= -1 and p.labels.max() < n
    assert ((p.scores >= 0) & (p.scores <= 1)).all() and (p.scores[p.labels < 0] == 0).all()
    assert 0 < p.scores[p.labels >= 0].min() and p.scores[p.labels >= 0].mean() < 1


def test_erosion_shrinks_and_dilation_bloats_masks(events):
    gt = make_perception("gt")
    for e in events:
        ref = gt.perceive(e).labels
        eroded = _clean(erode=2).perceive(e).labels
        assert ((eroded >= 0) <= (ref >= 0)).all()                              # only ever less
        assert (eroded[eroded >= 0] == ref[eroded >= 0]).all()                  # and the same labels
        assert (eroded >= 0).sum() < (ref >= 0).sum()
        assert np.array_equal(_clean(erode=2).perceive(e).instances >= 0, eroded >= 0)
        bloated = _clean(dilate=2).perceive(e).labels
        assert (bloated >= 0).sum() > (ref >= 0).sum()
    # each instance on its own: erosion keeps a subset of its mask, by at least its outline
    e = events[0]
    for object_id, mask in e.instance_masks.items():
        if mask.sum() > 200 and object_id.split("|")[0] in categories():
            one = SimpleNamespace(depth_frame=e.depth_frame, metadata=e.metadata, instance_masks={object_id: mask})
            shrunk = _clean(erode=1).perceive(one).labels >= 0
            assert (shrunk <= mask).all() and shrunk.sum() < mask.sum()


def test_false_labels_are_other_categories_of_similar_size(events):
    gt = make_perception("gt")
    e = events[0]
    ref = gt.perceive(e).labels
    wrong = _clean(false_label=1.0).perceive(e).labels
    labelled = ref >= 0
    assert (wrong[labelled] != ref[labelled]).all()
    neighbours = size_neighbours()
    for r, w in set(zip(ref[labelled].tolist(), wrong[labelled].tolist())):
        assert w in neighbours[r]
    anyone = _clean(false_label=1.0, confusion="random").perceive(e).labels
    assert (anyone[labelled] != ref[labelled]).all()


@pytest.mark.parametrize("flags", [
    {"miss": 1.5}, {"miss": -0.1}, {"false_label": "high"}, {"erode": -1}, {"erode": 1.5}, {"dilate": 99},
    {"erode": 1, "dilate": 1}, {"score_noise": 2}, {"confusion": "colour"}, {"seed": -1}, {"seed": 0.5},
    {"blur": 1},
])
def test_bad_noisy_flags_are_clear_errors(flags):
    with pytest.raises(BadInput, match="noisy"):
        make_perception("noisy", **flags)


def test_bad_learned_flags_are_clear_errors(tmp_path):
    with pytest.raises(BadInput, match="threshold"):
        make_perception("learned", threshold=1.5)
    with pytest.raises(BadInput, match="no trained segmentation network"):
        make_perception("learned", checkpoint=str(tmp_path / "none.pt"))
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(KeqaError, match="not a keqa segmentation checkpoint"):
        make_perception("learned", checkpoint=str(junk))
    with pytest.raises(BadInput, match="learned"):
        make_perception("learned", colour=True)


def test_learned_runs_the_shipped_network_on_the_camera_alone(events):
    p = make_perception("learned")
    assert p.path == segnet.SHIPPED / segnet.NAME               # the test home has no model of its own
    made = p.checkpoint.made
    assert made["command"].startswith("keqa train segmentation") and "seed" in made and made["split"] == "train"
    n = len(categories())
    for e in events[:2]:
        # an event with no instance masks, segmentation or metadata: learned needs none of them
        camera_only = SimpleNamespace(frame=e.frame, depth_frame=e.depth_frame)
        out = p.perceive(camera_only)
        assert out.labels.shape == e.frame.shape[:2] and out.labels.dtype == np.int16
        assert out.labels.min() >= -1 and out.labels.max() < n
        assert ((out.scores >= p.threshold) | (out.labels == -1)).all() and (out.scores[out.labels < 0] == 0).all()
        assert (out.labels >= 0).any()
        assert np.array_equal(out.labels, p.perceive(e).labels)    # the same whatever else the event holds
    with pytest.raises(KeqaError, match="depth"):
        p.perceive(SimpleNamespace(frame=events[0].frame, depth_frame=None))


def test_a_tiny_training_run_writes_a_loadable_checkpoint(url, tmp_path):
    from keqa.perception import train
    from keqa.perception.frames import training_frames

    with psycopg.connect(url) as conn:
        checkpoint = train.train(conn, frames=4, epochs=1, seed=0, size=32, progress=False)
        again = training_frames(conn, 4, 0, 32)                  # the second time from the cache
    path = checkpoint.save(tmp_path / "seg.pt")
    loaded = segnet.load(path)
    assert loaded.made["command"] == "keqa train segmentation --frames 4 --epochs 1 --seed 0 --size 32"
    assert loaded.made["frames"] == 4 and loaded.made["seed"] == 0 and loaded.categories == categories()
    assert again.rooms and all(thor.split(thor.parse_room_id(r)[0]) == "train" for r in again.rooms)
    assert again.rgb.shape == (4, 32, 32, 3) and again.labels.shape == (4, 32, 32) and (again.labels >= 0).any()
    p = make_perception("learned", checkpoint=str(path), threshold=0.0)
    e = SimpleNamespace(frame=again.rgb[0], depth_frame=again.depth[0].astype(np.float32))
    out = p.perceive(e)
    assert out.labels.shape == (32, 32) and out.labels.max() < len(categories())


def test_eval_on_test_rooms_scores_gt_perfectly_and_noise_less(url):
    import torch

    from keqa.eval.segmentation import evaluate

    with psycopg.connect(url) as conn:
        threads = torch.get_num_threads()
        report = evaluate(conn, rooms=1, per_room=2, modes={"gt": {}, "noisy": {}}, progress=False, threads=1)
    assert report["frames"] == 2 and report["split"] == "test"
    assert report["threads"] == 1 and torch.get_num_threads() == threads     # timed on one, then restored
    gt, noisy = report["modes"]["gt"], report["modes"]["noisy"]
    assert gt["miou"] == 100.0 and gt["pixel_accuracy"] == 100.0
    assert set(gt["iou"]) == set(report["pixel_share"])
    assert 0 < noisy["miou"] < 100 and noisy["pixel_accuracy"] < 100


def test_cli_train_segmentation_help_and_bad_size():
    run = subprocess.run([*KEQA, "train", "segmentation", "--help"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and "--frames" in run.stdout and "--size" in run.stdout
    run = subprocess.run([*KEQA, "eval", "segmentation", "--help"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0 and "--rooms" in run.stdout
    run = subprocess.run([*KEQA, "train", "segmentation", "--size", "100"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "multiple of 16" in run.stderr and "Traceback" not in run.stderr
