DROP TABLE IF EXISTS keqa.phrase_embeddings;
ALTER EXTENSION keqa UPDATE TO '1.6';
UPDATE keqa.kg_entities SET match_key = keqa.phrase_key(label)
 WHERE match_key IS DISTINCT FROM keqa.phrase_key(label);
UPDATE keqa.category_forms SET match_key = keqa.phrase_key(form)
 WHERE match_key IS DISTINCT FROM keqa.phrase_key(form);
UPDATE keqa.kg_curated_clauses SET phrase_key = keqa.phrase_key(phrase)
 WHERE phrase IS NOT NULL AND phrase_key IS DISTINCT FROM keqa.phrase_key(phrase);
