# Smoke tests of the otoc executable: output and exit status (0 ok, 2 bad input).
add_test(NAME cli_exit_codes
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/exit_codes.sh $<TARGET_FILE:otoc>)
