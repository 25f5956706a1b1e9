-- Programs over the scene graph of the session's room: the object-set algebra that K-EQA's
-- answer programs are written in, and the category sets that plan programs read.
--
-- A session says which room it reads (SET keqa.room = 'FloorPlan28_v3'); keqa.scene_graph_objects
-- and keqa.scene_graph_relations show that room's graph, so one program runs on any room.
-- An object set is a sorted text[] of object ids. Phrases are as the question says them; the
-- word-linking functions turn them into categories and entities, once per call: a phrase is linked
-- before the room's objects are read, never once per object, and a phrase linked before is read
-- back (keqa.named_categories, keqa.clause_categories). The functions that read tables keep
-- generic plans (plan_cache_mode): each call brings new arrays and phrases, and planning the view
-- anew for them cost several times what running it does.

-- The objects of the categories a phrase names: "salt shakers" -> the ids of the room's SaltShaker
-- objects; "tables" -> its dining, coffee and side tables, desks and counter tops.
CREATE FUNCTION keqa.objects_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE o.category = ANY (keqa.named_categories($1))
$$;

-- Every object of the room ("objects near a sink" starts from all of them).
CREATE FUNCTION keqa.objects_all() RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}') FROM keqa.scene_graph_objects o
$$;

-- The objects whose category has knowledge in the curated graph: ('UsedFor', 'cut food') -> the
-- room's knives. Curated triplets are one edge each (a type's own knowledge, as reviewed), so
-- any max_hops of 1 or more reads them all.
CREATE FUNCTION keqa.objects_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE $3 >= 1 AND o.category = ANY (keqa.clause_categories($1, $2))
$$;

-- The objects of a set that stand in a scene relation (in, contain, on, holding, above, below,
-- near) to at least one object of another set.
CREATE FUNCTION keqa.objects_related(subjects text[], relation text, targets text[]) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(DISTINCT r.subject_id ORDER BY r.subject_id), '{}')
      FROM keqa.scene_graph_relations r
     WHERE r.subject_id = ANY($1) AND r.relation = $2 AND r.object_id = ANY($3)
$$;

CREATE FUNCTION keqa.objects_and(a text[], b text[]) RETURNS text[]
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(x ORDER BY x), '{}') FROM (SELECT unnest($1) INTERSECT SELECT unnest($2)) s(x)
$$;

CREATE FUNCTION keqa.objects_or(a text[], b text[]) RETURNS text[]
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(x ORDER BY x), '{}') FROM (SELECT unnest($1) UNION SELECT unnest($2)) s(x)
$$;

-- An Enumerating answer: the categories of a set with their counts, by category name (bytewise,
-- the same on every server).
CREATE FUNCTION keqa.enumerate_objects(ids text[]) RETURNS jsonb
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(jsonb_agg(jsonb_build_object('category', category, 'count', n) ORDER BY category COLLATE "C"), '[]')
      FROM (SELECT o.category, count(*)::integer AS n FROM keqa.scene_graph_objects o
             WHERE o.object_id = ANY($1) GROUP BY o.category) c
$$;

-- Category sets for plan programs, read against keqa.scene_priori_relations_joint.
CREATE FUNCTION keqa.categories_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT keqa.named_categories($1)
$$;

CREATE FUNCTION keqa.categories_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT CASE WHEN $3 >= 1 THEN keqa.clause_categories($1, $2) ELSE '{}' END
$$;
