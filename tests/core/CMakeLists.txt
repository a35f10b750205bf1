add_executable(otoc_core_tests
  main.cpp
  test_derivatives.cpp
  test_integrators.cpp
  test_algorithm.cpp
  test_reproduction.cpp
  test_regime.cpp
  test_exact_gradient.cpp
  test_complex_step.cpp
  test_lbfgsb.cpp
  test_bound_heavy.cpp
  test_rounding.cpp
  test_convergence.cpp
  test_spec.cpp
  test_cost.cpp
  test_floor.cpp
  test_floor_grid.cpp
  test_sensitivities.cpp)
target_link_libraries(otoc_core_tests PRIVATE otoc::codec doctest::doctest otoc::flags)
# White-box tests of the generic problem types and passes.
target_include_directories(otoc_core_tests PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
target_compile_definitions(otoc_core_tests PRIVATE
  OTOC_REFERENCE_JSON="${PROJECT_SOURCE_DIR}/tests/core/data/presets.json"
  OTOC_BOUND_HEAVY_JSON="${PROJECT_SOURCE_DIR}/tests/core/data/bound_heavy.json"
  OTOC_REGIME_CASES_JSON="${PROJECT_SOURCE_DIR}/tests/data/regime_cases.json")
doctest_discover_tests(otoc_core_tests)
