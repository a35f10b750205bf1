# Smoke tests of the otoc executable: output and exit status (0 ok, 2 bad input).
add_test(NAME cli_exit_codes
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/exit_codes.sh $<TARGET_FILE:otoc>)

# otoc sweep / sweep-merge end to end, through the executable.
add_executable(otoc_cli_tests test_sweep_cli.cpp)
target_link_libraries(otoc_cli_tests PRIVATE nlohmann_json::nlohmann_json doctest::doctest otoc::flags)
target_compile_definitions(otoc_cli_tests PRIVATE OTOC_BIN="$<TARGET_FILE:otoc>")
add_dependencies(otoc_cli_tests otoc)
doctest_discover_tests(otoc_cli_tests TEST_PREFIX "cli: ")

# What otoc prints against the codec's JSON Schemas (tests/codec/schema_support.py).
add_test(NAME cli_schemas
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_schemas.py
          $<TARGET_FILE:otoc> $<TARGET_FILE:otoc_codec_tool>)
set_tests_properties(cli_schemas PROPERTIES TIMEOUT 300)
