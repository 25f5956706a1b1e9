-- The spatial predicates over 3D boxes (x, y up, z; metres) and voxels.
-- An apple resting on a countertop, a mug 10 cm from the apple, a shelf above the counter, a
-- drawer under it, and a fridge that contains an egg.
CREATE TEMP TABLE boxes (name text PRIMARY KEY, box cube);
INSERT INTO boxes VALUES
    ('counter', cube(ARRAY[0.0, 0.0, 0.0], ARRAY[2.0, 0.9, 0.6])),
    ('apple',   cube(ARRAY[0.5, 0.9, 0.2], ARRAY[0.58, 0.98, 0.28])),
    ('mug',     cube(ARRAY[0.68, 0.9, 0.2], ARRAY[0.76, 1.0, 0.28])),
    ('shelf',   cube(ARRAY[0.2, 1.5, 0.0], ARRAY[1.2, 1.55, 0.3])),
    ('drawer',  cube(ARRAY[0.1, 0.5, 0.05], ARRAY[0.7, 0.7, 0.55])),
    ('fridge',  cube(ARRAY[3.0, 0.0, 0.0], ARRAY[3.8, 1.8, 0.7])),
    ('egg',     cube(ARRAY[3.2, 1.0, 0.3], ARRAY[3.25, 1.06, 0.35]));

SELECT a.name AS a, b.name AS b,
       keqa.box_supported_by(a.box, b.box) AS in_or_on,
       keqa.box_above(a.box, b.box) AS above,
       keqa.box_below(a.box, b.box) AS below,
       keqa.box_near(a.box, b.box) AS near
  FROM boxes a, boxes b
 WHERE a.name <> b.name
   AND (keqa.box_supported_by(a.box, b.box) OR keqa.box_above(a.box, b.box)
        OR keqa.box_below(a.box, b.box) OR keqa.box_near(a.box, b.box))
 ORDER BY 1, 2;

SELECT keqa.box_near(a.box, b.box) AS near_default, keqa.box_near(a.box, b.box, 0.05) AS near_5cm
  FROM boxes a, boxes b WHERE a.name = 'apple' AND b.name = 'mug';
SELECT round(keqa.box_volume(box)::numeric, 6) AS apple_volume FROM boxes WHERE name = 'apple';
SELECT round(keqa.box_footprint_distance(a.box, b.box)::numeric, 3) AS apple_fridge_footprint
  FROM boxes a, boxes b WHERE a.name = 'apple' AND b.name = 'fridge';

-- Voxels (points) against the counter: inside it, on its top face, higher above it, below, near.
SELECT p AS voxel,
       keqa.point_in(p, c.box) AS "in", keqa.point_on(p, c.box) AS "on", keqa.point_above(p, c.box) AS above,
       keqa.point_below(p, c.box) AS below, keqa.point_near(p, c.box) AS near
  FROM boxes c,
       unnest(ARRAY[cube(ARRAY[1.0, 0.5, 0.3]), cube(ARRAY[1.0, 1.0, 0.3]), cube(ARRAY[1.0, 1.5, 0.3]),
                    cube(ARRAY[1.1, 1.5, 0.8]), cube(ARRAY[2.1, 0.5, 0.3]), cube(ARRAY[5.0, 0.5, 0.3])]) AS p
 WHERE c.name = 'counter';

-- NULL gives NULL; a malformed box is PostgreSQL's own error.
SELECT keqa.box_near(NULL, cube(0)) AS null_box, keqa.point_on(cube(ARRAY[0, 0, 0]), NULL) AS null_point;
SELECT keqa.box_near('not a cube', cube(0));
