-- Takes back what step 0008 granted in this database. The role keqa_reader and the current user's
-- membership in it stay: roles are the whole server's, and other keqa databases on it may use them.
ALTER DEFAULT PRIVILEGES IN SCHEMA keqa REVOKE SELECT ON TABLES FROM keqa_reader;
REVOKE SELECT ON ALL TABLES IN SCHEMA keqa FROM keqa_reader;
REVOKE USAGE ON SCHEMA keqa FROM keqa_reader;
