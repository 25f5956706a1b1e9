-- The keqa extension: its version and every function it holds.
SELECT extname, extversion, extnamespace::regnamespace AS schema FROM pg_extension WHERE extname = 'keqa';

SELECT p.proname, pg_get_function_identity_arguments(p.oid) AS arguments,
       pg_get_function_result(p.oid) AS result, p.provolatile AS volatility
  FROM pg_proc p
  JOIN pg_depend d ON d.classid = 'pg_proc'::regclass AND d.objid = p.oid AND d.deptype = 'e'
  JOIN pg_extension e ON e.oid = d.refobjid
 WHERE e.extname = 'keqa'
 ORDER BY 1, 2;
