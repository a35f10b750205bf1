# The doc-test: every console and sh block of README.md and docs/*.md run against this
# build (tests/docs/doctest.py lists what it leaves out and why).
add_test(NAME "docs: console blocks of README.md and docs/"
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/doctest.py
          --source ${PROJECT_SOURCE_DIR} --build ${CMAKE_BINARY_DIR})
set_tests_properties("docs: console blocks of README.md and docs/" PROPERTIES TIMEOUT 300)
