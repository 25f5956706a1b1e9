"""``keqa scenes load``: rooms into PostgreSQL, one transaction per FloorPlan.

First the facts about object types (categories the scene data has, which are structural, the
receptacles' in/on kinds, the room types a category occurs in) and the 120 layouts. Then, per
FloorPlan, its rooms are built (in worker processes) and written: room rows upserted, never
deleted (questions and memory runs refer to them); their objects replaced (COPY into a staging
table, parents computed there by the database, then into scene_objects); their relations
recomputed. An interrupted load leaves every FloorPlan either as it was or wholly replaced.
"""

from __future__ import annotations

import multiprocessing
import time
from collections import Counter
from dataclasses import dataclass, field

from tqdm import tqdm

from keqa.kg.conceptnet import camel_words
from keqa.scenes import relations, rooms, thor


@dataclass
class LoadReport:
    floorplans: int = 0
    rooms: int = 0
    objects: Counter = field(default_factory=Counter)   # by placement
    relations: int = 0
    seconds: float = 0.0


def load_facts(conn) -> None:
    """Object categories the scene data has (the knowledge-graph import keeps and relabels them),
    the structural ones, receptacle kinds, the room types of each category, the 120 layouts."""
    types = sorted({o["objectType"] for objs in thor.scene_metadata().values() for o in objs})
    with conn.cursor() as cur:
        cur.executemany("INSERT INTO keqa.object_categories (category, label) VALUES (%s, %s) "
                        "ON CONFLICT (category) DO NOTHING", [(t, camel_words(t)) for t in types])
        cur.execute("UPDATE keqa.object_categories SET structural = category = ANY(%s)", (list(thor.STRUCTURAL),))
        cur.execute("DELETE FROM keqa.category_receptacles")
        cur.executemany("INSERT INTO keqa.category_receptacles (category, kind, source) VALUES (%s, %s, %s)",
                        [(c, kind, source) for c, (kind, source) in sorted(thor.receptacle_kinds().items())])
        cur.execute("DELETE FROM keqa.category_room_types")
        cur.executemany("INSERT INTO keqa.category_room_types (category, room_type, floorplans) VALUES (%s, %s, %s)",
                        [(c, rt, n) for (c, rt), n in sorted(thor.room_type_floorplans().items())])
        cur.executemany(
            """INSERT INTO keqa.scene_layouts (layout_id, floorplan, room_type, split) VALUES (%s, %s, %s, %s)
               ON CONFLICT (layout_id) DO UPDATE SET room_type = EXCLUDED.room_type, split = EXCLUDED.split""",
            [(thor.layout_id(fp), fp, thor.room_type(fp), thor.split(fp)) for fp in thor.FLOORPLANS])


def _cube(box) -> str:
    (x0, y0, z0), (x1, y1, z1) = box.tolist()
    return f"({x0:.5f}, {y0:.5f}, {z0:.5f}),({x1:.5f}, {y1:.5f}, {z1:.5f})"


def _rows(layout: list[rooms.Room]):
    for room in layout:
        for o in room.objects:
            yield (room.room_id, o.object_id, o.category, o.name, _cube(o.box),
                   [round(v, 5) for v in o.position.tolist()], [round(v, 5) for v in o.rotation.tolist()],
                   o.pickupable, o.placement)


def _build(job: tuple) -> tuple[list[tuple], list[tuple]]:
    """A worker's job: one FloorPlan's rooms (all its variants, or those named), as room rows and object rows."""
    floorplan, variants, seed, only = job
    layout = rooms.build_layout(floorplan, variants, seed, only)
    room_rows = [(r.room_id, thor.layout_id(floorplan), r.variant, r.agent_position.round(5).tolist(), r.agent_yaw)
                 for r in layout]
    return room_rows, list(_rows(layout))


def write_floorplan(conn, room_rows: list[tuple], object_rows: list[tuple]) -> tuple[Counter, int]:
    """Replace the rooms' objects and relations, in the caller's transaction."""
    ids = [r[0] for r in room_rows]
    with conn.cursor() as cur:
        cur.executemany(
            """INSERT INTO keqa.scene_rooms (room_id, layout_id, variant, agent_position, agent_yaw)
               VALUES (%s, %s, %s, %s, %s)
               ON CONFLICT (room_id) DO UPDATE SET agent_position = EXCLUDED.agent_position,
                                                   agent_yaw = EXCLUDED.agent_yaw""", room_rows)
    conn.execute("""CREATE TEMP TABLE staged_objects (room_id text, object_id text, category text, name text,
                        box cube, position double precision[], rotation double precision[],
                        pickupable boolean, placement text) ON COMMIT DROP""")
    with conn.cursor().copy("COPY staged_objects FROM STDIN") as copy:
        for row in object_rows:
            copy.write_row(row)
    relations.compute_parents(conn, ids)
    conn.execute("DELETE FROM keqa.scene_objects WHERE room_id = ANY(%s)", (ids,))
    conn.execute("""
        INSERT INTO keqa.scene_objects (room_id, object_id, category, name, box, position, rotation,
                                        parent_id, pickupable, placement)
        SELECT s.room_id, s.object_id, s.category, s.name, s.box, s.position, s.rotation,
               p.parent_id, s.pickupable, s.placement
          FROM staged_objects s LEFT JOIN staged_parents p USING (room_id, object_id)""")
    n = relations.compute(conn, ids)
    return Counter(r[-1] for r in object_rows), n


def load(conn, floorplans: list[int] | None = None, variants: int = thor.VARIANTS, seed: int = rooms.DEFAULT_SEED,
         workers: int = 1, progress: bool = True, only: set[str] | None = None) -> LoadReport:
    """Build and write the rooms of ``floorplans`` (default all), variants 0..variants-1 each; with
    ``only``, write just those room ids (each room is the same as in a full load: seeded per room).

    Each FloorPlan is its own transaction, so ``conn`` should have none open (or be in autocommit).
    """
    started = time.perf_counter()
    floorplans = sorted(set(floorplans or thor.FLOORPLANS))
    report = LoadReport(floorplans=len(floorplans))
    with conn.transaction():
        load_facts(conn)
    wanted = None if only is None else {
        fp: {int(r.rsplit("_v", 1)[1]) for r in only if r.rsplit("_v", 1)[0] == thor.layout_id(fp)} for fp in floorplans}
    jobs = [(fp, variants, seed, None if wanted is None else wanted[fp]) for fp in floorplans]
    bar = tqdm(total=sum(variants if w is None else len(w) for *_, w in jobs), desc="building and loading rooms", unit=" rooms", disable=not progress)
    # Spawned, not forked: a forked child would share this process's database connection.
    pool = multiprocessing.get_context("spawn").Pool(workers) if workers > 1 else None
    try:
        for room_rows, object_rows in (pool.imap(_build, jobs) if pool else map(_build, jobs)):
            if not room_rows:
                continue
            with conn.transaction():
                placements, n = write_floorplan(conn, room_rows, object_rows)
            report.rooms += len(room_rows)
            report.objects += placements
            report.relations += n
            bar.update(len(room_rows))
    finally:
        bar.close()
        if pool:
            pool.terminate()
    conn.execute("ANALYZE keqa.scene_objects")
    conn.execute("ANALYZE keqa.scene_relations")
    report.seconds = time.perf_counter() - started
    return report
