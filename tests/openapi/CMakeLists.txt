# The served OpenAPI document as a client sees it, with the npm packages
# pinned in package-lock.json (scripts/setup.sh --test): Spectral's standard
# ruleset at 0 errors and 0 warnings, and a TypeScript client generated from
# it that compiles under tsc --strict and runs a session against the server.
# Exit code 77 means skipped (the packages are not installed).
find_program(OTOC_NODE node)
if(OTOC_NODE)
  add_test(NAME openapi_lint
    COMMAND ${OTOC_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/lint.test.mjs $<TARGET_FILE:otoc-server>)
  set_tests_properties(openapi_lint PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180 LABELS openapi)
  add_test(NAME openapi_typed_client
    COMMAND ${OTOC_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/client.test.mjs $<TARGET_FILE:otoc-server>)
  set_tests_properties(openapi_typed_client PROPERTIES
    SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS openapi COST 10)  # started early (tests/server)
endif()
