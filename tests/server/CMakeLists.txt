# API tests against the real server: in-process on an ephemeral port, and as
# a child process for the kill -9 durability test.
add_executable(otoc_server_tests
  main.cpp
  support.cpp
  test_config.cpp
  test_jobs.cpp
  test_errors.cpp
  test_api.cpp
  test_durability.cpp)
target_link_libraries(otoc_server_tests PRIVATE otoc::server doctest::doctest otoc::flags)
target_compile_definitions(otoc_server_tests PRIVATE
  OTOC_SERVER_BIN="$<TARGET_FILE:otoc-server>")
add_dependencies(otoc_server_tests otoc-server)
doctest_discover_tests(otoc_server_tests TEST_PREFIX "server: " PROPERTIES TIMEOUT 60)
