# API tests against the real server: in-process on an ephemeral port, and as
# a child process for the kill -9 durability test. Unit tests of the pieces
# without a lock (job model, run_solve, event ring, retention) and of the
# store reach into server/src through the libraries they link.
find_package(SQLite3 REQUIRED)
# The doctest runner and the test server helpers, compiled once for both test executables.
# Every response the server tests' clients receive is recorded here, and
# held to the served openapi.json after the last of them (the fixture below).
set(OTOC_TEST_RESPONSES_DIR "${CMAKE_CURRENT_BINARY_DIR}/responses")
add_library(otoc_server_test_support OBJECT main.cpp support.cpp)
target_link_libraries(otoc_server_test_support PUBLIC otoc::server doctest::doctest otoc::flags)
target_compile_definitions(otoc_server_test_support PUBLIC
  OTOC_SERVER_BIN="$<TARGET_FILE:otoc-server>"
  OTOC_SERVER_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
  OTOC_TEST_RESPONSES_DIR="${OTOC_TEST_RESPONSES_DIR}")
add_executable(otoc_server_tests
  test_config.cpp
  test_model.cpp
  test_run_solve.cpp
  test_jobs.cpp
  test_errors.cpp
  test_api.cpp
  test_durability.cpp
  test_sweeps.cpp
  test_hostile.cpp
  test_search.cpp
  test_budget.cpp)
target_link_libraries(otoc_server_tests PRIVATE otoc_server_test_support otoc_server_sqlite
  SQLite::SQLite3)
add_dependencies(otoc_server_tests otoc-server)
doctest_discover_tests(otoc_server_tests TEST_PREFIX "server: " PROPERTIES TIMEOUT 60
  FIXTURES_REQUIRED responses)

# The short form of the hostile-load benchmark (scripts/hostile_load.sh):
# event streams, slow connections, long jobs and large reads against the
# real binary, with health and status probes timed throughout.
add_test(NAME "server: hostile load, short form"
  COMMAND ${PROJECT_SOURCE_DIR}/scripts/hostile_load.sh --short $<TARGET_FILE:otoc-server>)
set_tests_properties("server: hostile load, short form" PROPERTIES TIMEOUT 120 COST 10)

# docker/nginx.conf in front of otoc-server on loopback (skipped without nginx).
add_test(NAME "server: nginx in front, docker/nginx.conf"
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/nginx_test.sh $<TARGET_FILE:otoc-server>)
set_tests_properties("server: nginx in front, docker/nginx.conf" PROPERTIES TIMEOUT 60
  SKIP_RETURN_CODE 77)

# The store and engine tests, against SQLite and PostgreSQL, and the server
# on PostgreSQL: a cluster of their own, started by the fixture below before
# the first of them and stopped after the last (as root it runs as the
# postgres user, so its directory is under /tmp, not in the build tree).
pkg_check_modules(PQXX REQUIRED IMPORTED_TARGET libpqxx)
string(SHA1 otoc_pg_hash "${CMAKE_BINARY_DIR}")
string(SUBSTRING "${otoc_pg_hash}" 0 10 otoc_pg_hash)
set(OTOC_TEST_PG_DIR "/tmp/otoc-test-pg-${otoc_pg_hash}")
set(OTOC_PG_CLUSTER "${PROJECT_SOURCE_DIR}/tests/support/pg_cluster.sh")
add_executable(otoc_server_store_tests
  pg_support.cpp
  test_store.cpp
  test_migrations.cpp
  test_engine.cpp
  test_pg.cpp
  test_pg_queue.cpp
  test_cluster.cpp
  test_shutdown.cpp)
add_dependencies(otoc_server_store_tests otoc-server)  # test_cluster runs the binary
target_link_libraries(otoc_server_store_tests PRIVATE otoc_server_test_support otoc_server_local
  otoc_server_sqlite otoc_server_postgres SQLite::SQLite3 PkgConfig::PQXX)
target_compile_definitions(otoc_server_store_tests PRIVATE OTOC_PG_CLUSTER="${OTOC_PG_CLUSTER}")
add_test(NAME "server: postgres cluster start"
  COMMAND ${OTOC_PG_CLUSTER} start ${OTOC_TEST_PG_DIR})
add_test(NAME "server: postgres cluster stop"
  COMMAND ${OTOC_PG_CLUSTER} stop ${OTOC_TEST_PG_DIR})
set_tests_properties("server: postgres cluster start" PROPERTIES
  FIXTURES_SETUP postgres TIMEOUT 120)
set_tests_properties("server: postgres cluster stop" PROPERTIES
  FIXTURES_CLEANUP postgres TIMEOUT 60)
# 240 s: the cluster tests run 1,000 jobs on three server processes (at a
# load average of 9 that took over 90 s); their waits give up on a stall.
# COST: CTest starts the costliest tests first, and on a fresh clone it has no
# timings of an earlier run, so it would take them in the order declared; these
# hold the longest (the cluster tests, 10-25 s each), and started late one of
# them ends the suite with the other core idle.
doctest_discover_tests(otoc_server_store_tests TEST_PREFIX "server: " PROPERTIES TIMEOUT 240
  FIXTURES_REQUIRED postgres ENVIRONMENT "OTOC_TEST_PG_DIR=${OTOC_TEST_PG_DIR}" COST 20)

# The recorded responses: cleared before the first server test, validated
# against the served document after the last (the API, sweep and cluster
# tests alike: the cluster tests need the postgres fixture, so the check
# closes that one too rather than name two fixtures on each of them).
add_test(NAME "server: recorded responses cleared"
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${OTOC_TEST_RESPONSES_DIR})
set_tests_properties("server: recorded responses cleared" PROPERTIES
  FIXTURES_SETUP "responses;postgres")
add_test(NAME "server: every recorded response validates against openapi.json"
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/validate_responses.py
          $<TARGET_FILE:otoc-server> ${OTOC_TEST_RESPONSES_DIR})
set_tests_properties("server: every recorded response validates against openapi.json"
  PROPERTIES FIXTURES_CLEANUP "responses;postgres" TIMEOUT 600)
