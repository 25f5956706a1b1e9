-- keqa 1.1 -> 1.0: removes the spatial predicates
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.0'" to load this file. \quit

DROP FUNCTION keqa.point_near(p cube, b cube, threshold double precision);
DROP FUNCTION keqa.point_below(p cube, b cube, threshold double precision);
DROP FUNCTION keqa.point_above(p cube, b cube, threshold double precision);
DROP FUNCTION keqa.point_on(p cube, b cube, threshold double precision);
DROP FUNCTION keqa.point_in(p cube, b cube);
DROP FUNCTION keqa.box_below(a cube, b cube, threshold double precision);
DROP FUNCTION keqa.box_above(a cube, b cube, threshold double precision);
DROP FUNCTION keqa.box_supported_by(a cube, b cube, tolerance double precision);
DROP FUNCTION keqa.box_near(a cube, b cube, threshold double precision);
DROP FUNCTION keqa.box_volume(a cube);
DROP FUNCTION keqa.box_footprint_distance(a cube, b cube);
