-- Programs over the session room's scene graph (keqa 1.2; knowledge from the curated graph since
-- 1.3), on real objects of FloorPlan1's
-- default scene: the island countertop with an apple, a tomato, a bowl and a butter knife on
-- it; a second countertop with the salt and pepper shakers; the fridge with an egg in it; the
-- knife in a drawer (the drawer left out here).

-- Without a room the scene graph is an error, not an empty room. (Terse: the error's context
-- line differs between PostgreSQL versions.)
\set VERBOSITY terse
SELECT keqa.objects_all();
\set VERBOSITY default

BEGIN;
INSERT INTO keqa.scene_layouts VALUES ('FloorPlan1', 1, 'kitchen', 'train') ON CONFLICT DO NOTHING;
INSERT INTO keqa.scene_rooms (room_id, layout_id, variant) VALUES ('FloorPlan1_regress', 'FloorPlan1', 999);
INSERT INTO keqa.category_receptacles VALUES ('CounterTop', 'on', 'regress'), ('Fridge', 'in', 'regress'),
       ('Bowl', 'in', 'regress') ON CONFLICT DO NOTHING;
INSERT INTO keqa.scene_objects (room_id, object_id, category, box, position, rotation) VALUES
    ('FloorPlan1_regress', 'CounterTop|-00.08|+01.15|00.00', 'CounterTop', cube(ARRAY[-0.62, 1.102, -1.02], ARRAY[0.5, 1.118, 1.01]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'CounterTop|+00.69|+00.95|-02.48', 'CounterTop', cube(ARRAY[0.2, 0.901, -2.8], ARRAY[1.215, 0.917, -2.185]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'Apple|-00.47|+01.15|+00.48', 'Apple', cube(ARRAY[-0.518, 1.1, 0.423], ARRAY[-0.412, 1.213, 0.529]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'Tomato|-00.39|+01.14|-00.81', 'Tomato', cube(ARRAY[-0.438, 1.1, -0.867], ARRAY[-0.33, 1.174, -0.756]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'Bowl|+00.27|+01.10|-00.75', 'Bowl', cube(ARRAY[0.18, 1.1, -0.846], ARRAY[0.366, 1.188, -0.66]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'ButterKnife|-00.41|+01.11|-00.46', 'ButterKnife', cube(ARRAY[-0.426, 1.1, -0.594], ARRAY[-0.405, 1.107, -0.325]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'Knife|-01.70|+00.79|-00.22', 'Knife', cube(ARRAY[-1.798, 0.784, -0.385], ARRAY[-1.566, 0.798, -0.116]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'SaltShaker|+00.35|+00.90|-02.57', 'SaltShaker', cube(ARRAY[0.313, 0.9, -2.601], ARRAY[0.381, 1.011, -2.533]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'PepperShaker|+00.30|+00.90|-02.47', 'PepperShaker', cube(ARRAY[0.267, 0.9, -2.499], ARRAY[0.334, 1.014, -2.432]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'Fridge|-02.10|+00.00|+01.07', 'Fridge', cube(ARRAY[-2.377, -0.008, 0.571], ARRAY[-1.653, 1.959, 1.584]), '{0,0,0}', '{0,0,0}'),
    ('FloorPlan1_regress', 'Egg|-02.04|+00.81|+01.24', 'Egg', cube(ARRAY[-2.071, 0.784, 1.208], ARRAY[-2.012, 0.84, 1.281]), '{0,0,0}', '{0,0,0}');
-- Relations from the boxes by the extension's predicates.
INSERT INTO keqa.scene_relations
SELECT a.room_id, a.object_id, v.rel, b.object_id
  FROM keqa.scene_objects a
  JOIN keqa.scene_objects b ON b.room_id = a.room_id AND b.object_id <> a.object_id
  LEFT JOIN keqa.category_receptacles k ON k.category = b.category
 CROSS JOIN LATERAL (VALUES
       (CASE WHEN keqa.box_supported_by(a.box, b.box) THEN k.kind END),
       (CASE WHEN keqa.box_above(a.box, b.box) THEN 'above' END),
       (CASE WHEN keqa.box_below(a.box, b.box) THEN 'below' END),
       (CASE WHEN keqa.box_near(a.box, b.box) THEN 'near' END)) AS v(rel)
 WHERE a.room_id = 'FloorPlan1_regress' AND v.rel IS NOT NULL;

SET LOCAL keqa.room = 'FloorPlan1_regress';
SELECT keqa.objects_named('apples') AS apples, keqa.objects_named('a salt shaker') AS salt_shaker,
       keqa.objects_named('toilets') AS toilets, keqa.objects_named('xyzzy') AS nothing;
SELECT keqa.objects_with('UsedFor', 'cut food', 1) AS used_to_cut_food;
SELECT keqa.objects_with('IsA', 'produce', 1) AS a_type_of_produce, keqa.objects_with('IsA', 'fruit', 1) AS fruit_was_dropped;
SELECT keqa.objects_related(keqa.objects_all(), 'on', keqa.objects_named('countertop')) AS on_a_countertop;
SELECT keqa.objects_related(keqa.objects_all(), 'in', keqa.objects_named('fridge')) AS in_the_fridge;
SELECT keqa.objects_related(keqa.objects_named('pepper shaker'), 'near', keqa.objects_named('salt shaker')) AS pepper_near_salt;
-- How many objects used to cut food are near the salt shaker? None: the knife is in a drawer.
SELECT cardinality(keqa.objects_related(keqa.objects_with('UsedFor', 'cut food', 1), 'near',
                                        keqa.objects_named('salt shaker'))) AS answer;
SELECT keqa.enumerate_objects(keqa.objects_related(keqa.objects_all(), 'on', keqa.objects_named('counter top'))) AS what_is_on_a_counter;
SELECT keqa.objects_and(keqa.objects_with('IsA', 'produce', 1), keqa.objects_related(keqa.objects_all(), 'near', keqa.objects_named('bowl'))) AS produce_near_the_bowl,
       keqa.objects_or(keqa.objects_named('egg'), keqa.objects_named('tomato')) AS egg_or_tomato;
SELECT cardinality(keqa.objects_named('apples')) > cardinality(keqa.objects_named('eggs')) AS more_apples_than_eggs;
SELECT keqa.categories_named('salt shakers') AS salt_shakers, keqa.categories_with('UsedFor', 'cut food', 1) AS cut_food;
SELECT keqa.objects_and(NULL, '{a}') AS strict_null, keqa.enumerate_objects('{}') AS nothing_listed;
-- The memory graph of a run that does not exist is empty; the ground truth is the default.
SET LOCAL keqa.graph = 'memory';
SET LOCAL keqa.run = '-1';
SELECT keqa.objects_all() AS memory_objects;
SET LOCAL keqa.graph = 'gt';
SELECT cardinality(keqa.objects_all()) AS gt_objects;
ROLLBACK;
