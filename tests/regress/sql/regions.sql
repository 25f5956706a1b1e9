-- Memory's voxel key and occupancy rule, and the planner's regions (keqa 1.4), on a memory run
-- that perceived a bed and a pillow on it (boxes of FloorPlan301's default scene, rounded).

-- The key packs (i, j, k) as keqa.perception.fusion.pack does; occupancy needs a fifth of hits.
SELECT keqa.voxel_key(0, -3, 4) AS key, keqa.voxel_key(-1048576, 0, 1048575) AS extremes;
SELECT keqa.voxel_is_occupied(10, 2) AS a_fifth, keqa.voxel_is_occupied(10, 1) AS a_tenth,
       keqa.voxel_is_occupied(0, 0) AS never_hit;

BEGIN;
INSERT INTO keqa.scene_layouts VALUES ('FloorPlan301', 301, 'bedroom', 'train') ON CONFLICT DO NOTHING;
INSERT INTO keqa.scene_rooms (room_id, layout_id, variant) VALUES ('FloorPlan301_regress', 'FloorPlan301', 999);
INSERT INTO keqa.memory_runs (room_id, settings) VALUES ('FloorPlan301_regress', '{"voxel": 0.05}');
INSERT INTO keqa.perceived_objects (room_id, run_id, object_id, category, box, score, voxel_count)
SELECT 'FloorPlan301_regress', max(run_id), o.id, o.category, o.box, 1, 10
  FROM keqa.memory_runs, (VALUES
       ('Bed|p1', 'Bed', cube(ARRAY[0.0, 0.0, 0.0], ARRAY[1.5, 0.6, 2.0])),
       ('Pillow|p1', 'Pillow', cube(ARRAY[0.4, 0.6, 1.6], ARRAY[0.9, 0.75, 1.9]))) AS o(id, category, box)
 WHERE room_id = 'FloorPlan301_regress' GROUP BY o.id, o.category, o.box;
CREATE TEMP VIEW the_run AS SELECT max(run_id) AS run_id FROM keqa.memory_runs WHERE room_id = 'FloorPlan301_regress';

-- "Pillows on a bed": the layer on the bed's top (up to 0.25 m, and a cell's reach), over its
-- footprint; nothing above that layer.
SELECT count(*) AS cells, min(j) AS lowest, max(j) AS highest,
       min(i) AS i0, max(i) AS i1, min(k) AS k0, max(k) AS k1
  FROM the_run, keqa.plan_region_cells('FloorPlan301_regress', run_id,
       '[{"object1_category": "Pillow", "relation": "on", "object2_category": "Bed"}]',
       ARRAY[-1.0, 0.0, -1.0], ARRAY[3.0, 2.5, 3.0], 0.25);
-- "Above a bed" is another region: from a quarter metre over its top up.
SELECT count(*) AS cells, min(j) AS lowest, max(j) AS highest
  FROM the_run, keqa.plan_region_cells('FloorPlan301_regress', run_id,
       '[{"object1_category": "Painting", "relation": "above", "object2_category": "Bed"}]',
       ARRAY[-1.0, 0.0, -1.0], ARRAY[3.0, 2.5, 3.0], 0.25);
-- One cell asked alone (keqa.cell_related) as plan_region_cells asks it: the cell holding the bed's
-- top is on it, one two cells higher is not (it is above it); a cell beside the bed is near it, one
-- a metre off is not.
SELECT keqa.cell_related(cube(ARRAY[0.625, 0.625, 0.625]), cube(ARRAY[0.0, 0.0, 0.0], ARRAY[1.5, 0.6, 2.0]), 'on', 0.125) AS on_top,
       keqa.cell_related(cube(ARRAY[0.625, 1.125, 0.625]), cube(ARRAY[0.0, 0.0, 0.0], ARRAY[1.5, 0.6, 2.0]), 'on', 0.125) AS on_higher,
       keqa.cell_related(cube(ARRAY[0.625, 1.125, 0.625]), cube(ARRAY[0.0, 0.0, 0.0], ARRAY[1.5, 0.6, 2.0]), 'above', 0.125) AS above,
       keqa.cell_related(cube(ARRAY[1.625, 0.375, 0.625]), cube(ARRAY[0.0, 0.0, 0.0], ARRAY[1.5, 0.6, 2.0]), 'near', 0.125) AS near_side,
       keqa.cell_related(cube(ARRAY[2.125, 0.375, 0.625]), cube(ARRAY[0.0, 0.0, 0.0], ARRAY[1.5, 0.6, 2.0]), 'near', 0.125) AS far_side;
-- An anchor memory has not perceived leaves all unseen space relevant: it is named, and has no cells.
SELECT keqa.plan_unanchored('FloorPlan301_regress', run_id,
       '[{"object1_category": "Pillow", "relation": "on", "object2_category": "Bed"},
         {"object1_category": "Pillow", "relation": "near", "object2_category": "Sofa"}]') AS unanchored,
       (SELECT count(*) FROM keqa.plan_region_cells('FloorPlan301_regress', run_id,
            '[{"object1_category": "Pillow", "relation": "near", "object2_category": "Sofa"}]',
            ARRAY[-1.0, 0.0, -1.0], ARRAY[3.0, 2.5, 3.0], 0.25)) AS sofa_cells
  FROM the_run;
-- What memory has of a cell: its seen and occupied voxels.
INSERT INTO keqa.memory_voxels (room_id, run_id, i, j, k, key, seen, occupied)
SELECT 'FloorPlan301_regress', run_id, v.i, v.j, v.k, keqa.voxel_key(v.i, v.j, v.k), v.seen, v.occ
  FROM the_run, (VALUES (0, 0, 0, 5, 5), (4, 4, 4, 5, 0), (5, 0, 0, 3, 1), (-1, 0, 0, 2, 0)) AS v(i, j, k, seen, occ);
SELECT * FROM keqa.memory_cells('FloorPlan301_regress', (SELECT run_id FROM the_run), 0.05, 0.25) ORDER BY 1, 2, 3;
SELECT count(*) AS occupied FROM keqa.memory_voxels_occupied WHERE room_id = 'FloorPlan301_regress';
ROLLBACK;
