-- Words to graph entities and object categories: real look-ups on the imported ConceptNet
-- graph, then NULL and garbage, which give NULL (or PostgreSQL's own error), never a crash.

SELECT p, keqa.normalize_phrase(p)
  FROM unnest(ARRAY['A Game', '  the   Apples ', 'paper_towel-roll', 'baker''s dozen', 'Some of THE pens!',
                    'the', '***', '']) AS p;

SELECT keqa.phrase_variants('the knives');
SELECT keqa.phrase_variants('cookies');
SELECT keqa.phrase_variants('boxes');
SELECT keqa.phrase_variants('glass');
SELECT keqa.phrase_key('cutting foods'), keqa.phrase_key('store binary information');

-- The issue's examples.
SELECT keqa.word_to_knowledge_graph_entity('a game');
SELECT p, keqa.word_to_knowledge_graph_entity(p)
  FROM unnest(ARRAY['cut food', 'sports equipment', 'the apples', 'knives', 'geese', 'cookies',
                    'store binary information', 'listen to music', 'an herb', 'the TV',
                    'dry the body', 'sprots equipment']) AS p
 ORDER BY p;

SELECT p, keqa.word_to_scene_object_category(p)
  FROM unnest(ARRAY['pillows', 'a salt shaker', 'paper towel roll', 'tv', 'the fridge', 'a refrigerator',
                    'couches', 'alarm clocks', 'SaltShaker', 'house plants', 'knives', 'a remote',
                    'pilow', 'tissue box', 'tennis racquet', 'clock', 'lamp', 'table', 'salt']) AS p
 ORDER BY p;

-- NULL, empty, garbage, quotes, backslashes, SQL text, very long input.
SELECT keqa.word_to_knowledge_graph_entity(NULL) AS null_in, keqa.word_to_knowledge_graph_entity('') AS empty,
       keqa.word_to_knowledge_graph_entity('   ') AS blank, keqa.word_to_knowledge_graph_entity('xqzvjk') AS garbage;
SELECT keqa.word_to_knowledge_graph_entity('a knife''); DROP TABLE keqa.kg_edges; --') AS injection,
       keqa.word_to_knowledge_graph_entity(E'back\\slash\\') AS backslashes,
       keqa.word_to_knowledge_graph_entity('"quoted" ''words''') AS quotes;
SELECT keqa.word_to_knowledge_graph_entity(repeat('knife ', 2000)) AS ten_kb,
       keqa.word_to_scene_object_category(repeat('x', 10000)) AS ten_kb_category;
SELECT keqa.word_to_scene_object_category(NULL) AS null_in, keqa.word_to_scene_object_category('') AS empty,
       keqa.word_to_scene_object_category('!!!') AS punctuation;
SELECT count(*) AS edges_still_there FROM keqa.kg_edges;
-- A NUL byte cannot reach the functions: PostgreSQL refuses it in text.
SELECT keqa.word_to_knowledge_graph_entity('a' || chr(0));

-- keqa 1.7: lemmas as well as stems, without articles, possessives or a leading "for"/"to".
SELECT p, keqa.lemma_key(p)
  FROM unnest(ARRAY['for brushing teeth', 'to brush teeth', 'kept food cold', 'dry your hair', 'for baking',
                    'the', 'to']) AS p
 ORDER BY p;
SELECT p, l.entity, l.how, l.similarity
  FROM unnest(ARRAY['for brushing teeth', 'brushed teeth', 'kept food cold', 'a game', 'sprots equipment']) AS p,
       LATERAL keqa.phrase_link(p) l
 ORDER BY p;
SELECT keqa.irregular_forms() ->> 'teeth' AS teeth, keqa.irregular_forms() ->> 'left' AS left_means_itself;
-- A generic noun names every category the graph puts under it; a category's own name, that one.
SELECT p, array(SELECT c.category || ':' || c.how FROM keqa.phrase_categories(p) c) AS categories
  FROM unnest(ARRAY['tables', 'a light', 'counter', 'seats', 'kitchen appliances', 'pillows', 'xqzvjk']) AS p
 ORDER BY p;
SELECT keqa.categories_named('table') AS table_categories, keqa.categories_named(NULL) AS null_in;
