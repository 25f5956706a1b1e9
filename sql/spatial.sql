-- The spatial predicates of the K-EQA scene graph (Tan et al.), over 3D boxes as cube values in
-- AI2-THOR's axes: x and z on the floor, y up, metres. The same relations hold between a voxel
-- (a point) and a box, so the planner can ask which unseen space could hold a relevant object.
-- Which categories count as containers (in) or surfaces (on) is the caller's to say: these
-- predicates are the geometry. They are not STRICT, so PostgreSQL inlines them into the queries
-- that call them (a NULL box still gives NULL or false, never true).

-- Distance between the top-down (x, z) rectangles of two boxes; 0 when they overlap.
CREATE FUNCTION keqa.box_footprint_distance(a cube, b cube) RETURNS double precision
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT sqrt(
        greatest(cube_ll_coord(a, 1) - cube_ur_coord(b, 1), cube_ll_coord(b, 1) - cube_ur_coord(a, 1), 0) ^ 2 +
        greatest(cube_ll_coord(a, 3) - cube_ur_coord(b, 3), cube_ll_coord(b, 3) - cube_ur_coord(a, 3), 0) ^ 2)
$$;

CREATE FUNCTION keqa.box_volume(a cube) RETURNS double precision
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT (cube_ur_coord(a, 1) - cube_ll_coord(a, 1))
         * (cube_ur_coord(a, 2) - cube_ll_coord(a, 2))
         * (cube_ur_coord(a, 3) - cube_ll_coord(a, 3))
$$;

-- Near: the boxes are closer than the threshold (0.25 m). Symmetric. (Callers leave out the pair
-- of an object with itself: two objects may share a box.)
CREATE FUNCTION keqa.box_near(a cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT cube_distance(a, b) < threshold
$$;

-- A rests in or on B (Contain/In for a container B, Holding/On for a surface B): the boxes
-- overlap (touching counts, within tolerance), A's footprint centre lies over B's footprint,
-- A does not reach below B's bottom, and A is the smaller.
CREATE FUNCTION keqa.box_supported_by(a cube, b cube, tolerance double precision DEFAULT 0.02) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT cube_distance(a, b) <= tolerance
       AND (cube_ll_coord(a, 1) + cube_ur_coord(a, 1)) / 2 BETWEEN cube_ll_coord(b, 1) AND cube_ur_coord(b, 1)
       AND (cube_ll_coord(a, 3) + cube_ur_coord(a, 3)) / 2 BETWEEN cube_ll_coord(b, 3) AND cube_ur_coord(b, 3)
       AND cube_ll_coord(a, 2) >= cube_ll_coord(b, 2) - tolerance
       AND keqa.box_volume(a) < keqa.box_volume(b)
$$;

-- Above: the footprints overlap or are within the threshold, and B's top is below A's bottom.
CREATE FUNCTION keqa.box_above(a cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT keqa.box_footprint_distance(a, b) <= threshold
       AND cube_ur_coord(b, 2) <= cube_ll_coord(a, 2)
$$;

CREATE FUNCTION keqa.box_below(a cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT keqa.box_above(b, a, threshold)
$$;

-- A voxel (a point) inside a box.
CREATE FUNCTION keqa.point_in(p cube, b cube) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT cube_contains(b, p)
$$;

-- A voxel on a box: over its footprint, in the layer up to the threshold above its top face.
CREATE FUNCTION keqa.point_on(p cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT keqa.box_footprint_distance(p, b) = 0
       AND cube_ll_coord(p, 2) >= cube_ur_coord(b, 2)
       AND cube_ll_coord(p, 2) <= cube_ur_coord(b, 2) + threshold
$$;

-- A voxel above a box: within the threshold of its footprint and more than the threshold higher
-- than its top.
CREATE FUNCTION keqa.point_above(p cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT keqa.box_footprint_distance(p, b) <= threshold
       AND cube_ll_coord(p, 2) > cube_ur_coord(b, 2) + threshold
$$;

-- A voxel below a box: within the threshold of its footprint and lower than its bottom.
CREATE FUNCTION keqa.point_below(p cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT keqa.box_footprint_distance(p, b) <= threshold
       AND cube_ur_coord(p, 2) < cube_ll_coord(b, 2)
$$;

CREATE FUNCTION keqa.point_near(p cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT cube_distance(p, b) < threshold
$$;
