-- Memory's voxels and the planner's regions. A run's voxels are keyed by one bigint (21 bits an
-- axis, offset by 2^20 so negative indices stay positive); keqa.perception.fusion.pack packs them
-- the same way (tested). A voxel is occupied when at least a fifth of its observations hit a
-- surface in it: free-space observations carve away what was seen and is gone (an open door).
-- Like the spatial predicates, these functions are not STRICT, so they inline where they are called.

CREATE FUNCTION keqa.voxel_key(i integer, j integer, k integer) RETURNS bigint
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT (((i + 1048576)::bigint) << 42) | (((j + 1048576)::bigint) << 21) | (k + 1048576)::bigint
$$;

CREATE FUNCTION keqa.voxel_is_occupied(seen integer, occupied integer) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT occupied > 0 AND 5 * occupied >= seen      -- in integers: no numeric arithmetic per voxel
$$;

-- A box grown by ``by`` metres along x and z only (its footprint), not in height.
CREATE FUNCTION keqa.footprint_grown(b cube, by double precision) RETURNS cube
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT cube(array[cube_ll_coord(b, 1) - by, cube_ll_coord(b, 2), cube_ll_coord(b, 3) - by],
                array[cube_ur_coord(b, 1) + by, cube_ur_coord(b, 2), cube_ur_coord(b, 3) + by])
$$;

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

-- A planning cell related to an anchor's box as a relevant object would be: the voxel predicate
-- holds at the cell's probe against the grown anchor.
CREATE FUNCTION keqa.cell_related(centre cube, anchor cube, relation text, half double precision)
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
CREATE FUNCTION keqa.plan_region_cells(p_room text, p_run bigint, triplets jsonb,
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

-- The triplets' anchor categories that no object of the run's memory has yet.
CREATE FUNCTION keqa.plan_unanchored(p_room text, p_run bigint, triplets jsonb) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(DISTINCT x->>'object2_category' ORDER BY x->>'object2_category'), '{}')
      FROM jsonb_array_elements(triplets) x
     WHERE NOT EXISTS (SELECT 1 FROM keqa.perceived_objects o
                        WHERE o.room_id = p_room AND o.run_id = p_run AND o.category = x->>'object2_category')
$$;

-- What memory has of each planning cell (cell metres a side, whole voxels of `voxel` metres each):
-- how many of its voxels were seen, and how many are occupied.
CREATE FUNCTION keqa.memory_cells(p_room text, p_run bigint, voxel double precision, cell double precision)
RETURNS TABLE (i integer, j integer, k integer, seen integer, occupied integer)
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT floor(v.i * voxel / cell + 1e-9)::integer, floor(v.j * voxel / cell + 1e-9)::integer,
           floor(v.k * voxel / cell + 1e-9)::integer,
           count(*)::integer, count(*) FILTER (WHERE keqa.voxel_is_occupied(v.seen, v.occupied))::integer
      FROM keqa.memory_voxels_fused v
     WHERE v.room_id = p_room AND v.run_id = p_run
     GROUP BY 1, 2, 3
$$;
