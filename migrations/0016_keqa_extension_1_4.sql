-- The keqa extension 1.4: memory's voxel key and occupancy rule, and the planner's regions
-- (sql/regions.sql). The occupied voxels of every run as one view, which fusion's readers (objects,
-- export, counts) and the planner read: the occupancy rule is written once, in keqa.voxel_is_occupied.
-- depends: 0015_exploring_agent 0013_curated_knowledge

ALTER EXTENSION keqa UPDATE TO '1.4';

CREATE VIEW keqa.memory_voxels_occupied AS
SELECT room_id, run_id, i, j, k, seen, occupied
  FROM keqa.memory_voxels_fused
 WHERE keqa.voxel_is_occupied(seen, occupied);

GRANT SELECT ON keqa.memory_voxels_occupied TO keqa_agent;
