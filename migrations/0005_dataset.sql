-- The generated K-EQA questions, each with its two programs and its ground-truth answer.
-- Keyed by room, like every scene table.
-- depends: 0004_scene_priors

CREATE TABLE keqa.dataset_questions (
    room_id     text NOT NULL REFERENCES keqa.scene_rooms ON DELETE CASCADE,
    question_id text NOT NULL,
    subset      text NOT NULL CHECK (subset IN ('keqa', 'extension')),
    split       text NOT NULL CHECK (split IN ('train', 'test')),
    qtype       text NOT NULL CHECK (qtype IN ('existence', 'counting', 'comparing', 'enumerating')),
    tag         text NOT NULL,
    subtag      text NOT NULL,
    question    text NOT NULL,
    answer_sql  text NOT NULL,
    plan_sql    text NOT NULL,
    answer      jsonb NOT NULL,
    answer_text text NOT NULL,
    PRIMARY KEY (room_id, question_id)
);
CREATE INDEX dataset_questions_subset ON keqa.dataset_questions (subset, split, qtype);
