DROP TABLE keqa.dataset_questions;
