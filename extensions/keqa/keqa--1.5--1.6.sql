-- keqa 1.5 -> 1.6: the planner's regions several times faster, the same cells (sql/regions.sql,
-- sql/spatial.sql): the spatial predicates, the voxel key and the occupancy rule are no longer STRICT,
-- so PostgreSQL inlines them where they are called, and the occupancy rule compares integers;
-- plan_region_cells grows each anchor's box once and finds each cell's probe once (keqa.anchor_grown,
-- keqa.cell_probe, keqa.point_related).
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.6'" to load this file. \quit

ALTER FUNCTION keqa.box_footprint_distance(cube, cube) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.box_volume(cube) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.box_near(cube, cube, double precision) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.box_supported_by(cube, cube, double precision) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.box_above(cube, cube, double precision) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.box_below(cube, cube, double precision) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.point_in(cube, cube) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.point_on(cube, cube, double precision) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.point_above(cube, cube, double precision) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.point_below(cube, cube, double precision) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.point_near(cube, cube, double precision) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.voxel_key(integer, integer, integer) CALLED ON NULL INPUT;
ALTER FUNCTION keqa.footprint_grown(cube, double precision) CALLED ON NULL INPUT;

-- The point of a planning cell (centre, ``half`` a side) at which a relation to an anchor whose top
-- is at ``anchor_top`` is asked: on at the anchor's top height clamped to the cell, above at the
-- cell's top, below at its bottom, in and near at the centre. So a cell that straddles a bed's top
-- holds the layer on it.
CREATE FUNCTION keqa.cell_probe(centre cube, anchor_top double precision, relation text, half double precision)
RETURNS cube
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT CASE relation
        WHEN 'on' THEN cube(array[cube_ll_coord(centre, 1),
                                  least(greatest(anchor_top, cube_ll_coord(centre, 2) - half), cube_ll_coord(centre, 2) + half),
                                  cube_ll_coord(centre, 3)])
        WHEN 'above' THEN cube(array[cube_ll_coord(centre, 1), cube_ll_coord(centre, 2) + half - 0.001, cube_ll_coord(centre, 3)])
        WHEN 'below' THEN cube(array[cube_ll_coord(centre, 1), cube_ll_coord(centre, 2) - half + 0.001, cube_ll_coord(centre, 3)])
        ELSE centre
    END
$$;

-- The anchor's box as the cell's probe is asked against it: grown by half a cell (in its footprint
-- only for on, above and below), so a probe anywhere in the cell counts.
CREATE FUNCTION keqa.anchor_grown(anchor cube, relation text, half double precision) RETURNS cube
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT CASE WHEN relation IN ('on', 'above', 'below') THEN keqa.footprint_grown(anchor, half)
                ELSE cube_enlarge(anchor, half, 3) END
$$;

-- The voxel predicate of a relation (contain and holding put the object round the anchor: near it).
CREATE FUNCTION keqa.point_related(p cube, b cube, relation text) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT CASE relation
        WHEN 'in' THEN keqa.point_in(p, b)
        WHEN 'on' THEN keqa.point_on(p, b)
        WHEN 'above' THEN keqa.point_above(p, b)
        WHEN 'below' THEN keqa.point_below(p, b)
        ELSE keqa.point_near(p, b)
    END
$$;

CREATE OR REPLACE FUNCTION keqa.voxel_is_occupied(seen integer, occupied integer) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT occupied > 0 AND 5 * occupied >= seen      -- in integers: no numeric arithmetic per voxel
$$;

-- A planning cell related to an anchor's box as a relevant object would be: the voxel predicate
-- holds at the cell's probe against the grown anchor.
CREATE OR REPLACE FUNCTION keqa.cell_related(centre cube, anchor cube, relation text, half double precision)
RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT keqa.point_related(keqa.cell_probe(centre, cube_ur_coord(anchor, 2), relation, half),
                              keqa.anchor_grown(anchor, relation, half), relation)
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
         reach AS MATERIALIZED (SELECT a.relation, keqa.anchor_grown(a.box, a.relation, cell / 2) AS grown,
                          cube_ur_coord(a.box, 2) AS top,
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
         cells AS (SELECT r.relation, r.grown, r.top, ci, cj, ck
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
    -- the cell's centre and probe computed once a row (OFFSET 0), so the predicates inline on them
    SELECT DISTINCT c.ci, c.cj, c.ck
      FROM cells c,
           LATERAL (SELECT cube(array[lo[1] + (c.ci + 0.5) * cell, lo[2] + (c.cj + 0.5) * cell,
                                      lo[3] + (c.ck + 0.5) * cell]) AS centre OFFSET 0) m,
           LATERAL (SELECT keqa.cell_probe(m.centre, c.top, c.relation, cell / 2) AS probe OFFSET 0) p
     WHERE keqa.point_related(p.probe, c.grown, c.relation)
     ORDER BY 1, 2, 3
$$;
