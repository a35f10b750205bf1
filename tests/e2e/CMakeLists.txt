# The dashboard's end-to-end test (issue 4): the real otoc-server on a free
# port, the page in headless Chromium (Debian's chromium via playwright-core,
# both installed by scripts/setup.sh --test). Exit code 77 means skipped.
find_program(OTOC_NODE node)
if(TARGET otoc-server AND OTOC_NODE)
  add_test(NAME e2e_dashboard
    COMMAND ${OTOC_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/dashboard.test.mjs
            --server $<TARGET_FILE:otoc-server>
            --static ${CMAKE_CURRENT_SOURCE_DIR}/../../static)
  # RUN_SERIAL: its click-to-plot median is timed, the solve and the browser sharing 2
  # cores with nothing else. The sweep and run pages time nothing: they run beside others,
  # started early (COST) so as not to end the suite alone.
  set_tests_properties(e2e_dashboard PROPERTIES
    SKIP_RETURN_CODE 77 TIMEOUT 360 RUN_SERIAL TRUE LABELS e2e)
  # The sweep page: a two-axis sweep fills its heatmap, a cell opens its run.
  add_test(NAME e2e_sweeps
    COMMAND ${OTOC_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/sweeps.test.mjs
            --server $<TARGET_FILE:otoc-server>
            --static ${CMAKE_CURRENT_SOURCE_DIR}/../../static)
  set_tests_properties(e2e_sweeps PROPERTIES
    SKIP_RETURN_CODE 77 TIMEOUT 300 COST 10 LABELS e2e)
  # The run table over 500 stored jobs: page weight and requests at load, names, More.
  add_test(NAME e2e_runs
    COMMAND ${OTOC_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/runs.test.mjs
            --server $<TARGET_FILE:otoc-server>
            --static ${CMAKE_CURRENT_SOURCE_DIR}/../../static)
  set_tests_properties(e2e_runs PROPERTIES
    SKIP_RETURN_CODE 77 TIMEOUT 180 COST 10 LABELS e2e)
elseif(NOT OTOC_NODE)
  message(STATUS "node not found: the e2e_dashboard test is not registered")
endif()
# The regime map's per-pixel classifier against tests/data/regime_cases.json
# (node's own test runner; no packages, no browser).
if(OTOC_NODE)
  add_test(NAME dashboard_regime_cases
    COMMAND ${OTOC_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/regime.test.mjs)
  set_tests_properties(dashboard_regime_cases PROPERTIES TIMEOUT 30 LABELS dashboard)
  # The sweep page's re-run document: the points' axis values, the new method and K.
  add_test(NAME dashboard_sweep_rerun
    COMMAND ${OTOC_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/sweep-rerun.test.mjs)
  set_tests_properties(dashboard_sweep_rerun PROPERTIES TIMEOUT 30 LABELS dashboard)
endif()
