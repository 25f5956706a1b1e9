-- keqa 1.8 -> 1.9: faster linking of a program's words (issue 14.11). kg_relation looks the relation
-- up by its id and its name through their indexes before it compares names in any case (it lowered
-- every relation's name on each call); phrase_variants is string operations in PL/pgSQL, not a
-- query of seven regular-expression branches, and returns its variants in order. The same results
-- on the graph's 17,632 phrases and relation spellings (sql/knowledge.sql, sql/linking.sql).
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.9'" to load this file. \quit

CREATE OR REPLACE FUNCTION keqa.kg_relation(relation text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE AS $$
    -- by its id, then its name as written (both indexed), then its name in any case and spacing
    SELECT coalesce(
        (SELECT r.relation FROM keqa.kg_relations r WHERE r.relation = $1),
        (SELECT r.relation FROM keqa.kg_relations r WHERE r.name = $1),
        (SELECT r.relation FROM keqa.kg_relations r
          WHERE lower(r.name COLLATE "C") = lower(replace(replace($1, ' ', ''), '_', '') COLLATE "C")
          ORDER BY r.relation LIMIT 1))
$$;

CREATE OR REPLACE FUNCTION keqa.phrase_variants(phrase text) RETURNS SETOF text
LANGUAGE plpgsql IMMUTABLE STRICT PARALLEL SAFE ROWS 4 AS $$
DECLARE
    norm text := keqa.normalize_phrase(phrase);
    head text;
    last text;
    found text[];
BEGIN
    IF norm IS NULL THEN
        RETURN;
    END IF;
    head := coalesce(substring(norm FROM '^(.* )[^ ]+$'), '');
    last := substring(norm FROM '([^ ]+)$');
    found := ARRAY[norm, head || CASE last
        WHEN 'knives' THEN 'knife' WHEN 'wives' THEN 'wife' WHEN 'lives' THEN 'life' WHEN 'leaves' THEN 'leaf'
        WHEN 'loaves' THEN 'loaf' WHEN 'shelves' THEN 'shelf' WHEN 'halves' THEN 'half' WHEN 'wolves' THEN 'wolf'
        WHEN 'men' THEN 'man' WHEN 'women' THEN 'woman' WHEN 'children' THEN 'child' WHEN 'feet' THEN 'foot'
        WHEN 'teeth' THEN 'tooth' WHEN 'geese' THEN 'goose' WHEN 'mice' THEN 'mouse' WHEN 'people' THEN 'person'
        WHEN 'dice' THEN 'die' WHEN 'cacti' THEN 'cactus' WHEN 'fungi' THEN 'fungus' WHEN 'oxen' THEN 'ox' END];
    IF last ~ '[^aeiou]ies$' THEN
        found := found || (head || left(last, -3) || 'y');
    END IF;
    IF last ~ 'ves$' THEN
        found := found || (head || left(last, -3) || 'f') || (head || left(last, -3) || 'fe');
    END IF;
    IF last ~ '(s|x|z|ch|sh|o)es$' THEN
        found := found || (head || left(last, -2));
    END IF;
    IF last ~ '[^su]s$' AND length(last) > 2 THEN
        found := found || (head || left(last, -1));
    END IF;
    RETURN QUERY SELECT DISTINCT v FROM unnest(found) AS v WHERE v IS NOT NULL ORDER BY v;
END
$$;
