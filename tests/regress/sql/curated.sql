-- The curated K-EQA graph (keqa 1.3, migration 0013): the reviewed clauses, found by the phrase a
-- question says, by the stems of its words, or by the entity it links to.

-- Kept: "used to cut food" is the knife and the butter knife (the review added the butter knife).
SELECT keqa.curated_categories('UsedFor', 'cut food') AS used_to_cut_food;
SELECT verdict, phrase, categories, proposed_categories FROM keqa.kg_curated_clauses
 WHERE relation = '/r/UsedFor' AND entity = '/c/en/cut_food';
-- Its words in another form: the same stems, the same clause.
SELECT array(SELECT keqa.curated_categories('UsedFor', 'cutting food')) AS used_for_cutting_food,
       array(SELECT keqa.curated_categories('used for', 'the cut food')) AS relation_and_article_forgiven;
-- A phrase the review rewrote ("live room" is not English; the review says it as a person does).
SELECT count(*) > 0 AS rewritten_phrases FROM keqa.kg_curated_clauses
 WHERE verdict = 'keep' AND phrase_norm <> keqa.normalize_phrase(proposed_phrase);
-- Dropped clauses select nothing: "a type of fruit" (is a tomato one?), "found in a store" (vague).
SELECT array(SELECT keqa.curated_categories('IsA', 'fruit')) AS fruit,
       array(SELECT keqa.curated_categories('AtLocation', 'store')) AS store;
SELECT verdict FROM keqa.kg_curated_clauses WHERE relation = '/r/IsA' AND entity = '/c/en/fruit';
-- Another relation, an unknown phrase, NULLs: nothing.
SELECT array(SELECT keqa.curated_categories('IsA', 'cut food')) AS wrong_relation,
       array(SELECT keqa.curated_categories('UsedFor', 'zorblax quux')) AS unknown,
       array(SELECT keqa.curated_categories(NULL, 'cut food')) AS null_relation,
       array(SELECT keqa.curated_categories('UsedFor', NULL)) AS null_phrase;
-- Every curated triplet names a real type and comes from a kept clause.
SELECT count(*) AS orphans FROM keqa.knowledge_graph_curated g
  LEFT JOIN keqa.kg_curated_clauses k USING (relation, entity)
 WHERE k.verdict IS DISTINCT FROM 'keep';
SELECT count(*) AS unknown_types FROM keqa.knowledge_graph_curated g
 WHERE NOT EXISTS (SELECT 1 FROM keqa.object_categories c WHERE c.category = g.category);
