# The JSON contract: validation pointers, defaults, round trips, presets.
add_executable(otoc_codec_tests
  ../core/main.cpp
  test_codec.cpp
  test_sweep.cpp
  test_sweep_continuation.cpp
  test_schema.cpp
  test_sweep_bounds.cpp)
target_link_libraries(otoc_codec_tests PRIVATE otoc::codec doctest::doctest otoc::flags)
target_include_directories(otoc_codec_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/core)
doctest_discover_tests(otoc_codec_tests TEST_PREFIX "codec:")

# The codec's JSON Schemas against what it reads and writes, with a JSON
# Schema 2020-12 validator (Debian's python3-jsonschema).
add_executable(otoc_codec_tool codec_tool.cpp)
target_link_libraries(otoc_codec_tool PRIVATE otoc::codec otoc::flags)
add_test(NAME codec_schemas
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_schemas.py
          $<TARGET_FILE:otoc_codec_tool> ${CMAKE_CURRENT_SOURCE_DIR}/data/rejections.json)
set_tests_properties(codec_schemas PROPERTIES TIMEOUT 300 COST 10)  # started early (tests/server)
