-- The role keqa_agent stays (roles are the whole server's); what this database granted it goes.
REVOKE ALL ON ALL TABLES IN SCHEMA keqa FROM keqa_agent;
REVOKE USAGE ON SCHEMA keqa FROM keqa_agent;
DROP TABLE keqa.episodes;
DROP TABLE keqa.memory_plans;
