# API tests against the real server: in-process on an ephemeral port, and as
# a child process for the kill -9 durability test. Unit tests of the pieces
# without a lock (job model, run_solve, event ring, retention) and of the
# store reach into server/src.
find_package(SQLite3 REQUIRED)
add_executable(otoc_server_tests
  main.cpp
  support.cpp
  test_config.cpp
  test_model.cpp
  test_run_solve.cpp
  test_store.cpp
  test_jobs.cpp
  test_errors.cpp
  test_api.cpp
  test_durability.cpp
  test_sweeps.cpp
  test_hostile.cpp)
target_include_directories(otoc_server_tests PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
target_link_libraries(otoc_server_tests PRIVATE otoc::server SQLite::SQLite3 doctest::doctest
  otoc::flags)
target_compile_definitions(otoc_server_tests PRIVATE
  OTOC_SERVER_BIN="$<TARGET_FILE:otoc-server>"
  OTOC_SERVER_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
add_dependencies(otoc_server_tests otoc-server)
doctest_discover_tests(otoc_server_tests TEST_PREFIX "server: " PROPERTIES TIMEOUT 60)

# The short form of the hostile-load benchmark (scripts/hostile_load.sh):
# event streams, slow connections, long jobs and large reads against the
# real binary, with health and status probes timed throughout.
add_test(NAME "server: hostile load, short form"
  COMMAND ${PROJECT_SOURCE_DIR}/scripts/hostile_load.sh --short $<TARGET_FILE:otoc-server>)
set_tests_properties("server: hostile load, short form" PROPERTIES TIMEOUT 120)

# docker/nginx.conf in front of otoc-server on loopback (skipped without nginx).
add_test(NAME "server: nginx in front, docker/nginx.conf"
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/nginx_test.sh $<TARGET_FILE:otoc-server>)
set_tests_properties("server: nginx in front, docker/nginx.conf" PROPERTIES TIMEOUT 60
  SKIP_RETURN_CODE 77)
