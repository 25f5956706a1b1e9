"""Rooms from the real AI2-THOR data and their ground-truth scene graphs, in a real PostgreSQL.

A database of this module's own (migrated, no knowledge graph needed) holds a train and a test
FloorPlan of each room type, a few variants each.
"""

from __future__ import annotations

import os
import re
import subprocess
from collections import Counter, defaultdict

import numpy as np
import psycopg
import pytest

from conftest import KEQA
from keqa.db import database_url, fresh_database, migrate
from keqa.errors import BadInput
from keqa.scenes import geometry, loader, priors, quantities, relations, rooms, stats, thor

FLOORPLANS = [2, 27, 201, 227, 301, 327, 401, 427]     # a train and a test FloorPlan per room type
VARIANTS = 6
ROOMS = [thor.room_id(fp, v) for fp in FLOORPLANS for v in range(VARIANTS)]
BOX = """ARRAY[cube_ll_coord(box, 1), cube_ll_coord(box, 2), cube_ll_coord(box, 3),
               cube_ur_coord(box, 1), cube_ur_coord(box, 2), cube_ur_coord(box, 3)]"""


@pytest.fixture(scope="module")
def scenes_url(keqa_home) -> str:
    url = fresh_database(database_url(), "keqa_scenes")
    migrate.migrate(url)
    with psycopg.connect(url) as conn:
        loader.load(conn, FLOORPLANS, VARIANTS, workers=2, progress=False)
    return url


@pytest.fixture
def sconn(scenes_url):
    with psycopg.connect(scenes_url) as c:
        yield c
        c.rollback()


def fingerprint(conn, rooms_: list[str]) -> tuple:
    """A digest of the rooms' rows, objects and relations."""
    return tuple(conn.execute(f"""
        SELECT count(*), md5(coalesce(string_agg(t::text, '|' ORDER BY t::text), ''))
          FROM {table} t WHERE room_id = ANY(%s)""", (rooms_,)).fetchone()
                 for table in ("keqa.scene_rooms", "keqa.scene_objects", "keqa.scene_relations"))


def keqa(*args, url: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, **({"KEQA_DATABASE_URL": url} if url else {}))
    return subprocess.run([*KEQA, *args], capture_output=True, text=True, env=env, timeout=300)


# --- the data ---------------------------------------------------------------------------------

def test_the_data_has_120_floorplans_of_50_episodes_each():
    assert len(thor.FLOORPLANS) == 120 and set(thor.scene_metadata()) == {thor.layout_id(f) for f in thor.FLOORPLANS}
    episodes = {fp: len(thor.episodes()[thor.layout_id(fp)]) for fp in thor.FLOORPLANS}
    assert episodes == dict.fromkeys(thor.FLOORPLANS, 50)
    splits = Counter((thor.room_type(fp), thor.split(fp)) for fp in thor.FLOORPLANS)
    assert splits == {(rt, s): n for rt in thor.ROOM_TYPES for s, n in (("train", 25), ("test", 5))}
    assert thor.split(25) == "train" and thor.split(26) == "test" and thor.split(430) == "test"


def test_unity_rotation_order_makes_object_boxes_axis_aligned():
    """Turned by R = Ry·Rx·Rz, the object-oriented box of every default object turned about two or
    more axes is axis-aligned in the object's frame; the reverse order does not do that."""
    turned = [o for objs in thor.scene_metadata().values() for o in objs if o["objectOrientedBoundingBox"]
              and sum(abs((o["rotation"][k] + 180) % 360 - 180) > 5 for k in "xyz") >= 2]
    assert len(turned) > 100

    def aligned(o, matrix) -> bool:
        corners = np.array(o["objectOrientedBoundingBox"]["cornerPoints"])
        position = np.array([o["position"][k] for k in "xyz"])
        local = np.sort((corners - position) @ matrix, axis=0)
        return bool(np.all(local[3] - local[0] < 1e-3) and np.all(local[7] - local[4] < 1e-3))

    def reverse(rotation):   # x, then y, then z
        x, y, z = (geometry.rotation_matrix([a if i == j else 0 for j in range(3)]) for i, a in enumerate(rotation))
        return z @ y @ x

    rot = lambda o: [o["rotation"][k] for k in "xyz"]  # noqa: E731
    assert np.mean([aligned(o, geometry.rotation_matrix(rot(o))) for o in turned]) == 1.0
    assert np.mean([aligned(o, reverse(rot(o))) for o in turned]) < 0.5


def test_receptacle_kinds_come_from_the_simulators_lists_with_a_documented_supplement():
    kinds = thor.receptacle_kinds()
    assert kinds["Fridge"] == ("in", "InReceptacles")
    assert kinds["Bowl"] == ("in", "InReceptaclesThatOnlyCheckBottomFourCorners")
    assert kinds["CounterTop"] == ("on", "OnReceptacles")
    assert kinds["Bed"] == ("on", thor.SUPPLEMENT_SOURCE["on"])
    assert kinds["Toaster"] == ("in", thor.SUPPLEMENT_SOURCE["in"])
    receptacles = {o["objectType"] for objs in thor.scene_metadata().values() for o in objs if o["receptacle"]}
    assert receptacles <= set(kinds)


# --- loading ----------------------------------------------------------------------------------

def test_layouts_rooms_and_category_facts(sconn):
    rows = sconn.execute("SELECT room_type, split, count(*) FROM keqa.scene_layouts GROUP BY 1, 2").fetchall()
    assert {(rt, s): n for rt, s, n in rows} == {(rt, s): n for rt in thor.ROOM_TYPES
                                                  for s, n in (("train", 25), ("test", 5))}
    assert sconn.execute("SELECT count(*) FROM keqa.scene_layouts").fetchone()[0] == 120
    assert sconn.execute("SELECT floorplan, split FROM keqa.scene_layouts WHERE layout_id = 'FloorPlan28'"
                         ).fetchone() == (28, "test")
    rooms_by_split = dict(sconn.execute("""SELECT l.split, count(*) FROM keqa.scene_rooms r
                                             JOIN keqa.scene_layouts l USING (layout_id) GROUP BY 1"""))
    assert rooms_by_split == {"train": 4 * VARIANTS, "test": 4 * VARIANTS}
    assert sconn.execute("SELECT array_agg(category) FROM keqa.object_categories WHERE structural"
                         ).fetchone()[0] == ["Floor"]
    scene_types = {o["objectType"] for objs in thor.scene_metadata().values() for o in objs}
    assert scene_types <= {c for (c,) in sconn.execute("SELECT category FROM keqa.object_categories")}
    assert sconn.execute("SELECT kind, source FROM keqa.category_receptacles WHERE category = 'Fridge'"
                         ).fetchone() == ("in", "InReceptacles")
    assert sconn.execute("SELECT floorplans FROM keqa.category_room_types WHERE category = 'Apple' "
                         "AND room_type = 'kitchen'").fetchone() == (30,)
    assert sconn.execute("SELECT count(*) FROM keqa.category_room_types WHERE category = 'Apple'"
                         ).fetchone() == (1,)


def test_rooms_start_the_agent_where_the_episode_does(sconn):
    position, yaw = sconn.execute("SELECT agent_position, agent_yaw FROM keqa.scene_rooms "
                                  "WHERE room_id = 'FloorPlan201_v3'").fetchone()
    episode = thor.episode(201, 3)
    assert position == pytest.approx([episode["agent_position"][k] for k in "xyz"], abs=1e-4)
    assert yaw == episode["agent_rotation"]


def test_moved_objects_boxes_follow_their_poses(sconn):
    defaults = {fp: {o.object_id: o for o in thor.default_objects(fp)} for fp in FLOORPLANS}
    rows = sconn.execute(f"""SELECT room_id, object_id, name, position, rotation, {BOX}, parent_id IS NOT NULL
                               FROM keqa.scene_objects WHERE placement = 'moved' AND room_id = ANY(%s)""",
                         (ROOMS,)).fetchall()
    assert len(rows) > 100
    shifted = turned = 0
    for room, oid, name, position, rotation, box, has_parent in rows:
        fp, variant = thor.parse_room_id(room)
        pose = next(p for p in thor.episode(fp, variant)["starting_poses"] if p["name"] == name)
        assert position == pytest.approx([pose["position"][k] for k in "xyz"], abs=1e-4)
        assert rotation == pytest.approx([pose["rotation"][k] for k in "xyz"], abs=1e-4)
        box = np.array(box).reshape(2, 3)
        d = defaults[fp][oid]
        if geometry.same_turn(d, rotation):
            shifted += 1
            assert box == pytest.approx(d.box + (np.array(position) - d.position), abs=1e-4)
        else:
            turned += 1
            # Inside the axis-aligned box of the object-oriented box moved with the pose.
            oobb = next(o["objectOrientedBoundingBox"]["cornerPoints"] for o in thor.scene_metadata()[f"FloorPlan{fp}"]
                        if o["objectId"] == oid)
            moved = geometry.world_corners(geometry.local_corners(np.array(oobb), d.position, d.rotation),
                                           position, rotation)
            assert np.all(box[0] >= moved.min(axis=0) - 1e-3) and np.all(box[1] <= moved.max(axis=0) + 1e-3)
            assert np.all(box[1] - box[0] > 0)
    assert shifted > 20 and turned > 20
    # Moved objects land on something: a wrong turn would leave them floating or sunk.
    assert np.mean([r[-1] for r in rows]) > 0.9


def test_a_known_room_has_the_relations_its_geometry_implies(sconn):
    """FloorPlan2's fridge holds its lettuce; what the simulator puts on a counter is on it."""
    fridge, lettuce = "Fridge|-01.76|+00.00|00.00", "Lettuce|-01.71|+00.82|-00.14"
    with_lettuce = [r for (r,) in sconn.execute("""
        SELECT room_id FROM keqa.scene_objects WHERE object_id = %s AND placement = 'default' AND room_id = ANY(%s)""",
                                                (lettuce, ROOMS))]
    assert with_lettuce
    for room in with_lettuce:
        got = set(sconn.execute("""SELECT subject_id, relation, object_id FROM keqa.scene_relations
                                    WHERE room_id = %s AND %s IN (subject_id, object_id)""", (room, lettuce)))
        assert {(lettuce, "in", fridge), (fridge, "contain", lettuce)} <= got
        assert sconn.execute("SELECT parent_id FROM keqa.scene_objects WHERE room_id = %s AND object_id = %s",
                             (room, lettuce)).fetchone() == (fridge,)
    agreement = relations.parent_agreement(sconn, ROOMS)
    on_counters = agreement["pickupable"]["by_parent"]["CounterTop"]
    assert on_counters[0] > 20 and on_counters[1] > 0.9
    assert agreement["pickupable"]["agreement"] > 0.8


def test_relations_are_the_predicates_over_the_boxes(sconn):
    """Every relation row holds by its predicate, none pairs an object with itself or touches a
    structural object, near is symmetric, and each in/on has its contain/holding."""
    room = "FloorPlan301_v1"
    bad = sconn.execute("""
        SELECT r.* FROM keqa.scene_relations r
          JOIN keqa.scene_objects a ON a.room_id = r.room_id AND a.object_id = r.subject_id
          JOIN keqa.scene_objects b ON b.room_id = r.room_id AND b.object_id = r.object_id
          JOIN keqa.object_categories ca ON ca.category = a.category
          JOIN keqa.object_categories cb ON cb.category = b.category
          LEFT JOIN keqa.category_receptacles kb ON kb.category = b.category
          LEFT JOIN keqa.category_receptacles ka ON ka.category = a.category
         WHERE r.room_id = %s AND (a.object_id = b.object_id OR ca.structural OR cb.structural OR NOT CASE r.relation
               WHEN 'in' THEN kb.kind = 'in' AND keqa.box_supported_by(a.box, b.box)
               WHEN 'on' THEN kb.kind = 'on' AND keqa.box_supported_by(a.box, b.box)
               WHEN 'contain' THEN ka.kind = 'in' AND keqa.box_supported_by(b.box, a.box)
               WHEN 'holding' THEN ka.kind = 'on' AND keqa.box_supported_by(b.box, a.box)
               WHEN 'above' THEN keqa.box_above(a.box, b.box)
               WHEN 'below' THEN keqa.box_below(a.box, b.box)
               WHEN 'near' THEN keqa.box_near(a.box, b.box) END)""", (room,)).fetchall()
    assert bad == []
    # And none is missing: the full cross product of the room's objects gives the same rows.
    full = set(sconn.execute("""
        SELECT a.object_id, x.rel, b.object_id
          FROM keqa.scene_objects a JOIN keqa.scene_objects b ON b.room_id = a.room_id AND b.object_id <> a.object_id
          JOIN keqa.object_categories ca ON ca.category = a.category AND NOT ca.structural
          JOIN keqa.object_categories cb ON cb.category = b.category AND NOT cb.structural
          LEFT JOIN keqa.category_receptacles ka ON ka.category = a.category
          LEFT JOIN keqa.category_receptacles kb ON kb.category = b.category
         CROSS JOIN LATERAL (VALUES
               (CASE WHEN keqa.box_supported_by(a.box, b.box) THEN kb.kind END),
               (CASE WHEN keqa.box_supported_by(b.box, a.box) THEN
                     CASE ka.kind WHEN 'in' THEN 'contain' WHEN 'on' THEN 'holding' END END),
               (CASE WHEN keqa.box_above(a.box, b.box) THEN 'above' END),
               (CASE WHEN keqa.box_below(a.box, b.box) THEN 'below' END),
               (CASE WHEN keqa.box_near(a.box, b.box) THEN 'near' END)) x(rel)
         WHERE a.room_id = %s AND x.rel IS NOT NULL""", (room,)))
    stored = set(sconn.execute("SELECT subject_id, relation, object_id FROM keqa.scene_relations WHERE room_id = %s",
                               (room,)))
    assert stored == full and len(stored) > 100
    inverse = {"in": "contain", "on": "holding", "above": "below", "near": "near"}
    for s, rel, o in stored:
        if rel in inverse:
            assert (o, inverse[rel], s) in stored


def test_added_objects_rest_on_allowed_receptacles_and_overlap_nothing(sconn):
    boxes, fixed, parents = defaultdict(dict), set(), {}
    for room, oid, box, pickupable, parent in sconn.execute(
            f"SELECT room_id, object_id, {BOX}, pickupable, parent_id FROM keqa.scene_objects WHERE room_id = ANY(%s)",
            (ROOMS,)):
        boxes[room][oid] = np.array(box).reshape(2, 3)
        parents[room, oid] = parent
        if not pickupable:
            fixed.add((room, oid))
    added = sconn.execute("""
        SELECT a.room_id, a.object_id, a.category, p.category, a.parent_id,
               EXISTS (SELECT 1 FROM keqa.scene_relations r WHERE r.room_id = a.room_id AND r.subject_id = a.object_id
                          AND r.object_id = a.parent_id AND r.relation IN ('in', 'on'))
          FROM keqa.scene_objects a
          LEFT JOIN keqa.scene_objects p ON p.room_id = a.room_id AND p.object_id = a.parent_id
         WHERE a.placement = 'added' AND a.room_id = ANY(%s)""", (ROOMS,)).fetchall()
    assert len(added) > 200
    allowed = thor.allowed_receptacles()

    def encloses(outer, inner):
        return np.all(outer[0] <= inner[0] + geometry.TOUCH) and np.all(outer[1] >= inner[1] - geometry.TOUCH)

    for room, oid, category, parent_category, parent, related in added:
        assert parent_category in allowed[category], (room, oid, parent_category)
        assert related or parent_category == "Floor", (room, oid)
        a, p = boxes[room][oid], boxes[room][parent]
        for other, b in boxes[room].items():
            # Its receptacle, what rests in or on it, furniture round it or round its receptacle.
            if other in (oid, parent) or parents[room, other] == oid \
                    or (room, other) in fixed and (encloses(b, a) or encloses(b, p)):
                continue
            depth = np.minimum(a[1], b[1]) - np.maximum(a[0], b[0])
            assert not np.all(depth > geometry.TOUCH + 1e-4), (room, oid, other)   # boxes are stored rounded


def test_the_counting_answers_0_to_4_all_arise(sconn):
    dist = stats.count_distribution(sconn, ROOMS)
    assert set(dist) == set(thor.ROOM_TYPES)
    for room_type, categories in dist.items():
        assert len(categories) == len(quantities.counted_categories(room_type))
        total = sum(categories.values(), start=Counter())
        n = sum(total.values())
        assert all(total[k] / n > 0.05 for k in range(5)), (room_type, total)
        assert sum(v for k, v in total.items() if k > 4) / n < 0.02
    related = stats.related_count_distribution(sconn)
    assert {1, 2, 3} <= set(related["on"])


def test_same_seed_same_rooms_whatever_the_workers_and_another_seed_other_quantities(sconn, scenes_url):
    layout = [(r.room_id, [(o.object_id, o.box.tolist()) for o in r.objects]) for r in rooms.build_layout(301, 3)]
    again = [(r.room_id, [(o.object_id, o.box.tolist()) for o in r.objects]) for r in rooms.build_layout(301, 3)]
    assert layout == again
    other = rooms.build_layout(301, 3, seed=1)
    counts = lambda rs: [Counter(o.category for o in r.objects) for r in rs]  # noqa: E731
    assert counts(other) != counts(rooms.build_layout(301, 3))
    # The module's rooms were loaded by two workers; one worker (this process) writes the same.
    ids = [thor.room_id(301, v) for v in range(VARIANTS)]
    before = fingerprint(sconn, ids)
    with psycopg.connect(scenes_url) as conn:
        loader.load(conn, [301], VARIANTS, workers=1, progress=False)
    assert fingerprint(sconn, ids) == before


def test_reloading_replaces_objects_in_place_and_keeps_the_rooms(scenes_url):
    ids = [thor.room_id(401, v) for v in range(VARIANTS)]
    with psycopg.connect(scenes_url, autocommit=True) as conn:
        conn.execute("""INSERT INTO keqa.dataset_questions (room_id, question_id, subset, split, qtype, tag, subtag,
                                                             question, answer_sql, plan_sql, answer, answer_text)
                        VALUES ('FloorPlan401_v0', 'q1', 'keqa', 'train', 'counting', 't', 's', 'How many?',
                                'SELECT 1', 'SELECT 1', '1', '1')""")
        before = fingerprint(conn, ids)
        loader.load(conn, [401], VARIANTS, seed=7, progress=False)
        changed = fingerprint(conn, ids)
        loader.load(conn, [401], VARIANTS, progress=False)
        assert fingerprint(conn, ids) == before and changed[0] == before[0] and changed[1] != before[1]
        assert conn.execute("SELECT count(*) FROM keqa.dataset_questions WHERE room_id = 'FloorPlan401_v0'"
                            ).fetchone() == (1,)
        conn.execute("DELETE FROM keqa.dataset_questions WHERE question_id = 'q1'")


def test_priors_come_from_training_rooms_only(sconn):
    n = priors.refresh(sconn)
    assert n > 100
    split = dict(sconn.execute("""SELECT r.room_id, l.split FROM keqa.scene_rooms r
                                    JOIN keqa.scene_layouts l USING (layout_id)"""))
    category = {(r, o): c for r, o, c in sconn.execute("SELECT room_id, object_id, category FROM keqa.scene_objects")}
    pairs, subjects = Counter(), defaultdict(set)
    test_only = set()
    for room, s, rel, o in sconn.execute("SELECT room_id, subject_id, relation, object_id FROM keqa.scene_relations"):
        key = (category[room, s], rel, category[room, o])
        if split[room] == "train":
            pairs[key] += 1
            subjects[key].add((room, s))
        else:
            test_only.add(key)
    test_only -= set(pairs)
    structural = {c for (c,) in sconn.execute("SELECT category FROM keqa.object_categories WHERE structural")}
    totals = Counter(c for (room, _), c in category.items() if split[room] == "train" and c not in structural)
    got = {(a, r, b): (c, p) for a, r, b, c, p in sconn.execute("SELECT * FROM keqa.scene_priors")}
    assert set(got) == set(pairs) and test_only and not test_only & set(got)
    for key, (count, probability) in got.items():
        assert count == pairs[key]
        assert probability == pytest.approx(len(subjects[key]) / totals[key[0]], rel=1e-6)
    joint = sconn.execute("SELECT count(*) FROM keqa.scene_priori_relations_joint").fetchone()[0]
    assert joint == n


# --- the command line -------------------------------------------------------------------------

def test_cli_shows_a_room_and_loads(scenes_url):
    done = keqa("scenes", "show", "FloorPlan2_v0", "-r", "contain", url=scenes_url)
    assert done.returncode == 0, done.stderr
    assert "FloorPlan2_v0: FloorPlan2 variant 0, kitchen, train split" in done.stdout
    assert "Fridge|-01.76|+00.00|00.00 contain" in done.stdout and "placement" in done.stdout
    done = keqa("scenes", "load", "-f", "FloorPlan427", "-n", "2", "-q", url=scenes_url)
    assert done.returncode == 0, done.stderr
    assert "loaded 2 rooms of 1 FloorPlans" in done.stdout
    done = keqa("scenes", "stats", url=scenes_url)
    assert done.returncode == 0, done.stderr
    assert "layouts by split: test 20, train 100" in done.stdout and "metadata parents" in done.stdout


@pytest.mark.parametrize("args, message", [
    (("scenes", "show", "FloorPlan999_v1"), "unknown room 'FloorPlan999_v1'"),
    (("scenes", "show", "kitchen"), "unknown room 'kitchen'"),
    (("scenes", "show", "FloorPlan5_v2"), "room FloorPlan5_v2 is not loaded"),
    (("scenes", "load", "--floorplans", "FloorPlan31"), "unknown FloorPlan 'FloorPlan31'"),
    (("scenes", "load", "-f", "1,500"), "unknown FloorPlan '500'"),
    (("scenes", "show", "FloorPlan2_v0", "-r", "under"), "unknown relation under"),
])
def test_cli_rejects_unknown_rooms_and_floorplans_clearly(scenes_url, args, message):
    done = keqa(*args, url=scenes_url)
    assert done.returncode == 2
    assert message in done.stderr and "Traceback" not in done.stderr


def test_floorplan_lists_and_ranges():
    from keqa.cli.scenes import parse_floorplans

    assert parse_floorplans(["1,FloorPlan201", "301-303"]) == [1, 201, 301, 302, 303]
    assert parse_floorplans(None) is None


@pytest.mark.parametrize("value, message", [
    ("30-26", "the range 30-26 holds no FloorPlan"), (",", "no FloorPlan in ','"), ("", "no FloorPlan in ''"),
    (" , ,", "no FloorPlan in"),
])
def test_an_empty_floorplan_selection_is_an_error_not_everything(value, message):
    """Issue 14.5: `-f 30-26` and `-f ,` selected nothing, which loaded all 120 FloorPlans."""
    from keqa.cli.scenes import parse_floorplans

    with pytest.raises(BadInput, match=re.escape(message)):
        parse_floorplans([value])
