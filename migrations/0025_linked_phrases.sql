-- A phrase linked once is read back: keqa.linked_names holds the categories phrase_categories gives
-- the phrases the graph and the categories know, keqa.linked_clauses those curated_categories gives
-- each kept clause's phrase, both filled by keqa.link_phrases() (the keqa extension 2.0) after
-- `keqa kg import`. Linking was half of an answer program's time on PostgreSQL (issue 14, item 11).
-- Whenever a table linking reads changes, the kept rows are forgotten (a look-up then links anew,
-- with the same result) until the next fill. The room's objects leave out structural categories
-- by an array of them, not a join of every category: the same rows, and a cheaper start for the
-- many small reads a program makes.
-- depends: 0024_memory_fold_checks

CREATE TABLE keqa.linked_names (
    phrase_norm text PRIMARY KEY,
    categories  text[] NOT NULL
);

CREATE TABLE keqa.linked_clauses (
    relation    text NOT NULL,   -- as programs write it: the relation's name ('UsedFor')
    phrase_norm text NOT NULL,
    categories  text[] NOT NULL,
    PRIMARY KEY (relation, phrase_norm)
);

CREATE FUNCTION keqa.linked_phrases_forget() RETURNS trigger
LANGUAGE plpgsql AS $$
BEGIN
    DELETE FROM keqa.linked_names;
    DELETE FROM keqa.linked_clauses;
    RETURN NULL;
END
$$;

DO $$
DECLARE
    t text;
BEGIN
    FOREACH t IN ARRAY ARRAY['kg_entities', 'kg_edges', 'kg_relations', 'kg_curated_clauses',
                             'knowledge_graph_curated', 'category_forms', 'category_entities'] LOOP
        EXECUTE format('CREATE TRIGGER linked_phrases_forget AFTER INSERT OR UPDATE OR DELETE OR TRUNCATE ON keqa.%I '
                       'FOR EACH STATEMENT EXECUTE FUNCTION keqa.linked_phrases_forget()', t);
    END LOOP;
END
$$;

ALTER EXTENSION keqa UPDATE TO '2.0';

CREATE OR REPLACE VIEW keqa.scene_graph_objects AS
    SELECT o.object_id, o.category, o.box
      FROM keqa.scene_objects o
     WHERE o.room_id = current_setting('keqa.room')
       AND coalesce(nullif(current_setting('keqa.graph', true), ''), 'gt') = 'gt'
       AND o.category <> ALL (ARRAY(SELECT c.category FROM keqa.object_categories c WHERE c.structural))
    UNION ALL
    SELECT p.object_id, p.category, p.box
      FROM keqa.perceived_objects p
     WHERE p.room_id = current_setting('keqa.room')
       AND current_setting('keqa.graph', true) = 'memory'
       AND p.run_id::text = current_setting('keqa.run', true)
       AND p.category <> ALL (ARRAY(SELECT c.category FROM keqa.object_categories c WHERE c.structural));

DO $$ BEGIN PERFORM keqa.link_phrases(); END $$;
