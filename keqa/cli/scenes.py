"""``keqa scenes``: rooms from the real AI2-THOR data, their ground-truth scene graphs, the priors."""

from __future__ import annotations

import os
import re
from collections import Counter

import typer
from rich.console import Console
from rich.table import Table

from keqa.db import connect, migrate
from keqa.errors import BadInput
from keqa.scenes import loader, priors as scene_priors, relations, rooms, stats as scene_stats, thor

app = typer.Typer(help="Rooms from the AI2-THOR data and their ground-truth scene graphs.", no_args_is_help=True)
console = Console()


def parse_floorplans(values: list[str] | None) -> list[int] | None:
    """'28', 'FloorPlan28', '1,201,301' and ranges '201-205' (repeatable) -> FloorPlan numbers."""
    if values is None or values == []:
        return None
    out = []
    for value in values:
        parts = [p.strip() for p in value.split(",") if p.strip()]
        if not parts:   # selecting nothing must not mean everything
            raise BadInput(f"no FloorPlan in {value!r}", hint="name FloorPlans like 28, 1,201,301 or 201-205; "
                           "leave -f out to load all 120")
        for part in parts:
            m = re.fullmatch(r"(?:FloorPlan)?(\d+)-(?:FloorPlan)?(\d+)", part, flags=re.IGNORECASE)
            if m:
                first, last = thor.parse_floorplan(m.group(1)), thor.parse_floorplan(m.group(2))
                chosen = [fp for fp in thor.FLOORPLANS if first <= fp <= last]
                if not chosen:
                    raise BadInput(f"the range {part} holds no FloorPlan", hint=f"write it low to high: {last}-{first}")
                out.extend(chosen)
            else:
                out.append(thor.parse_floorplan(part))
    return sorted(set(out))


@app.command()
def load(
    floorplans: list[str] = typer.Option(None, "--floorplans", "-f",
                                         help="FloorPlans to load: 28, FloorPlan28, 1,201,301 or 201-205 "
                                              "(repeatable; default all 120)."),
    variants: int = typer.Option(thor.VARIANTS, "--variants", "-n", min=1, max=thor.VARIANTS,
                                 help="Rooms per FloorPlan: variants 0..N-1 (episodes of the rearrangement data)."),
    seed: int = typer.Option(rooms.DEFAULT_SEED, "--seed", help="Seed of the quantity randomisation."),
    workers: int = typer.Option(os.cpu_count() or 1, "--workers", "-w", min=1,
                                help="Processes that build rooms (the rooms are the same for any number)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Build rooms and write them, their objects and relations into the database.

    Reloading replaces those rooms' objects and relations, one transaction per FloorPlan; room rows stay.
    """
    chosen = parse_floorplans(floorplans)
    migrate.migrate()
    with connect() as conn:
        report = loader.load(conn, chosen, variants, seed, workers, progress=not quiet)
    objects = ", ".join(f"{n:,} {p}" for p, n in sorted(report.objects.items()))
    console.print(f"loaded {report.rooms:,} rooms of {report.floorplans} FloorPlans (seed {seed}): "
                  f"{sum(report.objects.values()):,} objects ({objects}), {report.relations:,} relations "
                  f"in {report.seconds:.1f} s")
    console.print("scene priors are refreshed by `keqa scenes priors`")


@app.command()
def priors() -> None:
    """Recount keqa.scene_priors from the relations of the training rooms."""
    migrate.migrate()
    with connect() as conn:
        n = scene_priors.refresh(conn)
    console.print(f"scene priors: {n:,} (category, relation, category) rows from the training rooms")


@app.command()
def show(
    room: str = typer.Argument(..., help="A room id, e.g. FloorPlan28_v3."),
    relation: list[str] = typer.Option(["in", "on"], "--relation", "-r",
                                       help="Relations to list (repeatable): in, contain, on, holding, above, "
                                            "below, near."),
) -> None:
    """A room's objects (category, placement, parent, box) and relations."""
    thor.parse_room_id(room)
    known = {"in", "contain", "on", "holding", "above", "below", "near"}
    if set(relation) - known:
        raise BadInput(f"unknown relation {', '.join(sorted(set(relation) - known))}",
                       hint="choose from " + ", ".join(sorted(known)))
    with connect() as conn:
        head = conn.execute("""SELECT l.layout_id, l.room_type, l.split, r.variant, r.agent_position, r.agent_yaw
                                 FROM keqa.scene_rooms r JOIN keqa.scene_layouts l USING (layout_id)
                                WHERE r.room_id = %s""", (room,)).fetchone()
        if head is None:
            raise BadInput(f"room {room} is not loaded",
                           hint=f"load it: keqa scenes load --floorplans {thor.parse_room_id(room)[0]}")
        objects = conn.execute("""
            SELECT object_id, category, placement, coalesce(parent_id, '-'),
                   format('(%%s, %%s, %%s)-(%%s, %%s, %%s)', VARIADIC ARRAY(
                       SELECT round(c::numeric, 2)::text
                         FROM unnest(ARRAY[cube_ll_coord(box, 1), cube_ll_coord(box, 2), cube_ll_coord(box, 3),
                                           cube_ur_coord(box, 1), cube_ur_coord(box, 2), cube_ur_coord(box, 3)])
                              WITH ORDINALITY AS u(c, i) ORDER BY i))
              FROM keqa.scene_objects WHERE room_id = %s ORDER BY category, object_id""", (room,)).fetchall()
        counts = conn.execute("""SELECT relation, count(*) FROM keqa.scene_relations WHERE room_id = %s
                                  GROUP BY 1 ORDER BY 1""", (room,)).fetchall()
        listed = conn.execute("""SELECT subject_id, relation, object_id FROM keqa.scene_relations
                                  WHERE room_id = %s AND relation = ANY(%s) ORDER BY relation, subject_id, object_id""",
                              (room, relation)).fetchall()
    layout, room_type, split, variant, agent, yaw = head
    console.print(f"{room}: {layout} variant {variant}, {room_type.replace('_', ' ')}, {split} split; "
                  f"agent at ({agent[0]:.2f}, {agent[1]:.2f}, {agent[2]:.2f}) facing {yaw:.0f} degrees")
    # Plain columns, not a table: object ids stay whole in any terminal width.
    width = max(len(r[0]) for r in objects)
    typer.echo(f"{len(objects)} objects: id, category, placement, parent, box (x, y up, z; metres)")
    for oid, category, placement, parent, box in objects:
        typer.echo(f"  {oid:<{width}}  {category:<16} {placement:<8} {parent:<{width}}  {box}")
    typer.echo("relations: " + ", ".join(f"{r} {n}" for r, n in counts))
    for subject, rel, obj in listed:
        typer.echo(f"  {subject} {rel} {obj}")


@app.command()
def stats() -> None:
    """What the loaded rooms hold: counts, counting answers, agreement with the simulator's parents."""
    with connect() as conn:
        s = scene_stats.summary(conn)
        dist = scene_stats.count_distribution(conn)
        related = scene_stats.related_count_distribution(conn)
        agreement = relations.parent_agreement(conn)
    for name, values in s.items():
        console.print(f"{name}: " + (", ".join(f"{k} {v:,}" for k, v in values.items()) or "none"))
    table = Table("room type", "categories", *(f"count {n}" for n in range(5)), "5+",
                  title="rooms × pickupable categories of the room type, by count")
    for room_type in thor.ROOM_TYPES:
        if room_type not in dist:
            continue
        total = sum(dist[room_type].values(), start=Counter())
        n = sum(total.values())
        table.add_row(room_type, str(len(dist[room_type])), *(f"{total[k] / n:.0%}" for k in range(5)),
                      f"{sum(v for k, v in total.items() if k > 4) / n:.0%}")
    console.print(table)
    for rel, c in sorted(related.items()):
        n = sum(c.values())
        console.print(f"objects of a category {rel} one object, when any: "
                      + ", ".join(f"{k}: {c[k] / n:.0%}" for k in range(1, 5)) + f", 5+: "
                      f"{sum(v for k, v in c.items() if k > 4) / n:.0%}")
    for group, a in agreement.items():
        if a["pairs"]:
            console.print(f"metadata parents ({group} default-pose objects): {a['agreement']:.1%} of {a['pairs']:,} "
                          f"are in/on their parent by the relations; computed parent the same: {a['same_parent']:.1%}")
