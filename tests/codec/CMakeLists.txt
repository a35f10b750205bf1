# The JSON contract: validation pointers, defaults, round trips, presets.
add_executable(otoc_codec_tests
  ../core/main.cpp
  test_codec.cpp
  test_sweep.cpp
  test_sweep_bounds.cpp)
target_link_libraries(otoc_codec_tests PRIVATE otoc::codec doctest::doctest otoc::flags)
target_include_directories(otoc_codec_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/core)
doctest_discover_tests(otoc_codec_tests TEST_PREFIX "codec:")
