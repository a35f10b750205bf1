# The whole tree as its formatters would write it (see scripts/format.sh).
add_test(NAME format COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check.sh)
