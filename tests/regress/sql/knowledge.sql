-- Knowledge look-ups with the IsA closure, on the real K-EQA graph.

SELECT r, keqa.kg_relation(r) FROM unnest(ARRAY['/r/UsedFor', 'UsedFor', 'used for', 'isa', 'nonsense']) AS r;

-- The knife is found by "used to cut food".
SELECT keqa.categories_with_knowledge('UsedFor', keqa.word_to_knowledge_graph_entity('cut food'));
SELECT keqa.category_has_knowledge('Knife', 'UsedFor', keqa.word_to_knowledge_graph_entity('cut food')) AS knife,
       keqa.category_has_knowledge('Pillow', 'UsedFor', keqa.word_to_knowledge_graph_entity('cut food')) AS pillow;

-- A basketball by a two-hop IsA question: basketball IsA ball IsA game equipment.
SELECT * FROM keqa.knowledge_paths('IsA', keqa.word_to_knowledge_graph_entity('game equipment'), 2);
SELECT keqa.category_has_knowledge('BasketBall', 'IsA', '/c/en/game_equipment', 1) AS one_hop,
       keqa.category_has_knowledge('BasketBall', 'IsA', '/c/en/game_equipment', 2) AS two_hops;

-- Other real knowledge.
SELECT keqa.categories_with_knowledge('UsedFor', keqa.word_to_knowledge_graph_entity('listen to music'));
SELECT keqa.categories_with_knowledge('AtLocation', keqa.word_to_knowledge_graph_entity('refrigerator'));
SELECT keqa.categories_with_knowledge('IsA', keqa.word_to_knowledge_graph_entity('fruit'));
SELECT * FROM keqa.knowledge_paths('UsedFor', keqa.word_to_knowledge_graph_entity('tell time'), 2);

-- Wrong senses are gone: Apple the company, a watch as in "keep watch", a safe as "safe".
SELECT count(*) AS apple_company FROM keqa.knowledge_graph_relations
 WHERE entity1 = '/c/en/apple' AND entity2 IN ('/c/en/company', '/c/en/computer_brand', '/c/en/computing');
SELECT keqa.category_has_knowledge('Apple', 'IsA', '/c/en/fruit') AS apple_fruit,
       keqa.category_has_knowledge('Watch', 'IsA', '/c/en/shift') AS watch_shift,
       keqa.category_has_knowledge('Watch', 'UsedFor', '/c/en/tell_time') AS watch_tells_time;
SELECT count(*) AS watch_as_verb FROM keqa.knowledge_graph_relations
 WHERE entity2 = '/c/en/watch' AND relation = '/r/UsedFor';
SELECT entity1 FROM keqa.knowledge_graph_relations
 WHERE entity2 = '/c/en/safe' AND relation = '/r/AtLocation' ORDER BY 1;
SELECT count(*) AS safe_as_adjective FROM keqa.knowledge_graph_relations
 WHERE entity2 = '/c/en/safe' AND relation IN ('/r/HasProperty', '/r/Desires');
SELECT relation, entity2 FROM keqa.knowledge_graph_relations WHERE entity1 = '/c/en/remote' ORDER BY 1, 2;

-- Hops out of range, unknown relations and NULLs.
SELECT count(*) AS zero_hops FROM keqa.categories_with_knowledge('UsedFor', '/c/en/cut_food', 0);
SELECT count(*) AS many_hops FROM keqa.categories_with_knowledge('IsA', '/c/en/game_equipment', 99);
SELECT count(*) AS unknown_relation FROM keqa.categories_with_knowledge('Nonsense', '/c/en/cut_food');
SELECT count(*) AS null_entity FROM keqa.categories_with_knowledge('UsedFor', NULL);
SELECT keqa.category_has_knowledge(NULL, 'UsedFor', '/c/en/cut_food') AS null_category;
