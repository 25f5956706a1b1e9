-- The room's objects by a join again, linking anew on every call (the keqa extension 1.9), no kept rows.
CREATE OR REPLACE VIEW keqa.scene_graph_objects AS
    SELECT o.object_id, o.category, o.box
      FROM keqa.scene_objects o JOIN keqa.object_categories c ON c.category = o.category
     WHERE o.room_id = current_setting('keqa.room')
       AND coalesce(nullif(current_setting('keqa.graph', true), ''), 'gt') = 'gt'
       AND NOT c.structural
    UNION ALL
    SELECT p.object_id, p.category, p.box
      FROM keqa.perceived_objects p JOIN keqa.object_categories c ON c.category = p.category
     WHERE p.room_id = current_setting('keqa.room')
       AND current_setting('keqa.graph', true) = 'memory'
       AND p.run_id::text = current_setting('keqa.run', true)
       AND NOT c.structural;

ALTER EXTENSION keqa UPDATE TO '1.9';

DO $$
DECLARE
    t text;
BEGIN
    FOREACH t IN ARRAY ARRAY['kg_entities', 'kg_edges', 'kg_relations', 'kg_curated_clauses',
                             'knowledge_graph_curated', 'category_forms', 'category_entities'] LOOP
        EXECUTE format('DROP TRIGGER linked_phrases_forget ON keqa.%I', t);
    END LOOP;
END
$$;

DROP FUNCTION keqa.linked_phrases_forget();
DROP TABLE keqa.linked_clauses;
DROP TABLE keqa.linked_names;
