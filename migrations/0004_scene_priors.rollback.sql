DROP VIEW keqa.scene_priori_relations_joint;
DROP TABLE keqa.scene_priors;
