-- Takes back what step 0014 granted in this database. The role keqa_sandbox and its defaults stay:
-- roles are the whole server's, and other keqa databases on it may use it (as step 0008's role).
ALTER DEFAULT PRIVILEGES IN SCHEMA keqa REVOKE SELECT ON TABLES FROM keqa_sandbox;
REVOKE SELECT ON ALL TABLES IN SCHEMA keqa FROM keqa_sandbox;
REVOKE USAGE ON SCHEMA keqa FROM keqa_sandbox;
DO $$
BEGIN
    EXECUTE format('REVOKE CONNECT ON DATABASE %I FROM keqa_sandbox', current_database());
END
$$;
