-- keqa 1.6 -> 1.5: the predicates STRICT again and the regions' functions as 1.5 had them.
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.5'" to load this file. \quit

ALTER FUNCTION keqa.box_footprint_distance(cube, cube) STRICT;
ALTER FUNCTION keqa.box_volume(cube) STRICT;
ALTER FUNCTION keqa.box_near(cube, cube, double precision) STRICT;
ALTER FUNCTION keqa.box_supported_by(cube, cube, double precision) STRICT;
ALTER FUNCTION keqa.box_above(cube, cube, double precision) STRICT;
ALTER FUNCTION keqa.box_below(cube, cube, double precision) STRICT;
ALTER FUNCTION keqa.point_in(cube, cube) STRICT;
ALTER FUNCTION keqa.point_on(cube, cube, double precision) STRICT;
ALTER FUNCTION keqa.point_above(cube, cube, double precision) STRICT;
ALTER FUNCTION keqa.point_below(cube, cube, double precision) STRICT;
ALTER FUNCTION keqa.point_near(cube, cube, double precision) STRICT;
ALTER FUNCTION keqa.voxel_key(integer, integer, integer) STRICT;
ALTER FUNCTION keqa.footprint_grown(cube, double precision) STRICT;

CREATE OR REPLACE FUNCTION keqa.voxel_is_occupied(seen integer, occupied integer) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT occupied > 0 AND occupied >= 0.2 * seen
$$;

-- A planning cell related to an anchor's box as a relevant object would be: the voxel predicate
-- (on, in, near, above, below) holds at some point of the cell. On, above and below are asked at
-- the cell's point nearest the layer they need (the point at the anchor's top height, clamped to
-- the cell; the cell's top; its bottom), against the anchor's footprint grown by half a cell; in and
-- near at its centre against the box grown by half a cell. So a cell that straddles a bed's top
-- holds the layer on it. Contain/holding put the object round the anchor: near it.
CREATE OR REPLACE FUNCTION keqa.cell_related(centre cube, anchor cube, relation text, half double precision)
RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT CASE relation
        WHEN 'in' THEN keqa.point_in(centre, cube_enlarge(anchor, half, 3))
        WHEN 'on' THEN keqa.point_on(
            cube(array[cube_ll_coord(centre, 1),
                       least(greatest(cube_ur_coord(anchor, 2), cube_ll_coord(centre, 2) - half),
                             cube_ll_coord(centre, 2) + half),
                       cube_ll_coord(centre, 3)]),
            keqa.footprint_grown(anchor, half))
        WHEN 'above' THEN keqa.point_above(
            cube(array[cube_ll_coord(centre, 1), cube_ll_coord(centre, 2) + half - 0.001, cube_ll_coord(centre, 3)]),
            keqa.footprint_grown(anchor, half))
        WHEN 'below' THEN keqa.point_below(
            cube(array[cube_ll_coord(centre, 1), cube_ll_coord(centre, 2) - half + 0.001, cube_ll_coord(centre, 3)]),
            keqa.footprint_grown(anchor, half))
        ELSE keqa.point_near(centre, cube_enlarge(anchor, half, 3))     -- near, contain, holding
    END
$$;

-- The plan program's triplets (a jsonb array of rows with object1_category, relation,
-- object2_category, as keqa.scene_priori_relations_joint has them) turned into the planning cells
-- of the run's memory where a relevant object can be: per triplet and perceived object of its
-- object2 category, the cells of the box lo..hi (cell metres a side) related to it. A triplet whose
-- anchor no perceived object has yet is in keqa.plan_unanchored: it leaves all unseen space relevant.
-- Regions of no triplet are no region: "pillows on a bed" makes the layer on a bed relevant, never
-- the space above it.
CREATE OR REPLACE FUNCTION keqa.plan_region_cells(p_room text, p_run bigint, triplets jsonb,
                                       lo double precision[], hi double precision[], cell double precision)
RETURNS TABLE (i integer, j integer, k integer)
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    WITH t AS (SELECT DISTINCT x->>'relation' AS relation, x->>'object2_category' AS category
                 FROM jsonb_array_elements(triplets) x),
         anchors AS (SELECT DISTINCT t.relation, o.box
                       FROM t JOIN keqa.perceived_objects o
                         ON o.room_id = p_room AND o.run_id = p_run AND o.category = t.category),
         -- per anchor, only the cells a predicate can reach: 0.25 m and a cell round its box, and
         -- above (below) it the whole height over (under) it
         reach AS (SELECT a.relation, a.box,
                          cube(array[cube_ll_coord(a.box, 1) - 0.25 - cell,
                                     CASE WHEN a.relation = 'above' THEN cube_ur_coord(a.box, 2)
                                          WHEN a.relation = 'below' THEN lo[2]
                                          ELSE cube_ll_coord(a.box, 2) - 0.25 - cell END,
                                     cube_ll_coord(a.box, 3) - 0.25 - cell],
                               array[cube_ur_coord(a.box, 1) + 0.25 + cell,
                                     CASE WHEN a.relation = 'above' THEN hi[2]
                                          WHEN a.relation = 'below' THEN cube_ll_coord(a.box, 2)
                                          ELSE cube_ur_coord(a.box, 2) + 0.25 + cell END,
                                     cube_ur_coord(a.box, 3) + 0.25 + cell]) AS near
                     FROM anchors a),
         cells AS (SELECT r.relation, r.box, ci, cj, ck
                     FROM reach r,
                          generate_series(greatest(floor((cube_ll_coord(r.near, 1) - lo[1]) / cell)::integer, 0),
                                          least(floor((cube_ur_coord(r.near, 1) - lo[1]) / cell)::integer,
                                                ceil((hi[1] - lo[1]) / cell)::integer - 1)) ci,
                          generate_series(greatest(floor((cube_ll_coord(r.near, 2) - lo[2]) / cell)::integer, 0),
                                          least(floor((cube_ur_coord(r.near, 2) - lo[2]) / cell)::integer,
                                                ceil((hi[2] - lo[2]) / cell)::integer - 1)) cj,
                          generate_series(greatest(floor((cube_ll_coord(r.near, 3) - lo[3]) / cell)::integer, 0),
                                          least(floor((cube_ur_coord(r.near, 3) - lo[3]) / cell)::integer,
                                                ceil((hi[3] - lo[3]) / cell)::integer - 1)) ck)
    SELECT DISTINCT c.ci, c.cj, c.ck
      FROM cells c
     WHERE keqa.cell_related(cube(array[lo[1] + (c.ci + 0.5) * cell, lo[2] + (c.cj + 0.5) * cell,
                                        lo[3] + (c.ck + 0.5) * cell]), c.box, c.relation, cell / 2)
     ORDER BY 1, 2, 3
$$;

DROP FUNCTION keqa.point_related(cube, cube, text);
DROP FUNCTION keqa.anchor_grown(cube, text, double precision);
DROP FUNCTION keqa.cell_probe(cube, double precision, text, double precision);
