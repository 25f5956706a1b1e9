-- keqa 1.4 -> 1.3: removes memory's voxel functions and the planner's regions
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.3'" to load this file. \quit

DROP FUNCTION keqa.memory_cells(text, bigint, double precision, double precision);
DROP FUNCTION keqa.plan_unanchored(text, bigint, jsonb);
DROP FUNCTION keqa.plan_region_cells(text, bigint, jsonb, double precision[], double precision[], double precision);
DROP FUNCTION keqa.cell_related(cube, cube, text, double precision);
DROP FUNCTION keqa.footprint_grown(cube, double precision);
DROP FUNCTION keqa.voxel_is_occupied(integer, integer);
DROP FUNCTION keqa.voxel_key(integer, integer, integer);
