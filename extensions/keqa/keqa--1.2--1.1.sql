-- keqa 1.2 -> 1.1: removes the scene-graph programs
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.1'" to load this file. \quit

DROP FUNCTION keqa.categories_with(relation text, phrase text, max_hops integer);
DROP FUNCTION keqa.categories_named(phrase text);
DROP FUNCTION keqa.enumerate_objects(ids text[]);
DROP FUNCTION keqa.objects_or(a text[], b text[]);
DROP FUNCTION keqa.objects_and(a text[], b text[]);
DROP FUNCTION keqa.objects_related(subjects text[], relation text, targets text[]);
DROP FUNCTION keqa.objects_with(relation text, phrase text, max_hops integer);
DROP FUNCTION keqa.objects_all();
DROP FUNCTION keqa.objects_named(phrase text);
