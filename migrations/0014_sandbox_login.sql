-- The login programs run as (keqa.synth.executor): keqa_sandbox logs in on a connection of its own,
-- is no superuser, holds no role it could switch to (it is a member of none), is READ ONLY by default
-- and has its own statement timeout; it reads keqa's tables and views and writes nothing. Until this
-- step programs ran on the caller's connection after SET ROLE keqa_reader, which a program that
-- got past the executor's check could undo (issue 14.1). Roles belong to the whole server.
-- depends: 0013_curated_knowledge

DO $$
BEGIN
    IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'keqa_sandbox') THEN
        CREATE ROLE keqa_sandbox LOGIN NOSUPERUSER NOCREATEDB NOCREATEROLE NOREPLICATION NOBYPASSRLS NOINHERIT;
    END IF;
EXCEPTION
    WHEN duplicate_object OR unique_violation THEN
        NULL;  -- another keqa database on this server created it at the same moment
    WHEN insufficient_privilege THEN
        RAISE EXCEPTION 'keqa runs programs as the login role keqa_sandbox, and % may not create it: ask an '
                        'administrator to run the statements of migrations/0014_sandbox_login.sql (see README, '
                        'Security)', current_user;
END
$$;

-- Whoever made it, it must be what the executor relies on (it checks again on every connection).
DO $$
BEGIN
    IF (SELECT rolsuper OR rolcreaterole OR rolcreatedb OR rolreplication OR rolbypassrls
          FROM pg_roles WHERE rolname = 'keqa_sandbox')
       OR EXISTS (SELECT FROM pg_auth_members m JOIN pg_roles r ON r.oid = m.member
                   WHERE r.rolname = 'keqa_sandbox') THEN
        RAISE EXCEPTION 'the role keqa_sandbox has rights or memberships programs must not have: it must be '
                        'NOSUPERUSER NOCREATEDB NOCREATEROLE NOREPLICATION NOBYPASSRLS and a member of no role';
    END IF;
END
$$;

DO $$
BEGIN
    ALTER ROLE keqa_sandbox SET default_transaction_read_only = on;
    ALTER ROLE keqa_sandbox SET statement_timeout = '2s';
    ALTER ROLE keqa_sandbox SET idle_in_transaction_session_timeout = '60s';
    ALTER ROLE keqa_sandbox SET search_path = keqa, public;
EXCEPTION
    WHEN insufficient_privilege THEN
        RAISE NOTICE 'cannot set keqa_sandbox''s defaults (READ ONLY, a statement timeout): the executor sets '
                     'them in every transaction all the same';
END
$$;

-- Reads only, and directly: no membership to inherit or switch to.
DO $$
BEGIN
    EXECUTE format('GRANT CONNECT ON DATABASE %I TO keqa_sandbox', current_database());
END
$$;
GRANT USAGE ON SCHEMA keqa TO keqa_sandbox;
GRANT SELECT ON ALL TABLES IN SCHEMA keqa TO keqa_sandbox;
ALTER DEFAULT PRIVILEGES IN SCHEMA keqa GRANT SELECT ON TABLES TO keqa_sandbox;
