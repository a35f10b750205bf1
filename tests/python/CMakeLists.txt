# The Python package's tests (pytest, Debian's python3-pytest) against the
# wheel built from the extension above and installed in a fresh venv
# (install_wheel.sh), with the otoc executable of this build as the reference.
set(work ${CMAKE_CURRENT_BINARY_DIR})
add_test(NAME python_install
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_wheel.sh ${Python_EXECUTABLE}
          ${PROJECT_SOURCE_DIR}/python $<TARGET_FILE:otoc_python> ${work})
set_tests_properties(python_install PROPERTIES FIXTURES_SETUP python_venv TIMEOUT 300)

# One CTest test per file, so that ctest -j runs them side by side. The client's
# tests (and the service notebook's) start otoc-server: without it they are not added.
set(names solve errors sweep threads interrupt plot notebook)
set(server_env "")
if(TARGET otoc-server)
  list(APPEND names client service_notebook)
  set(server_env ";OTOC_SERVER=$<TARGET_FILE:otoc-server>")
endif()
foreach(name ${names})
  add_test(NAME python_${name}
    COMMAND ${work}/venv/bin/python -m pytest -q -p no:cacheprovider
            ${CMAKE_CURRENT_SOURCE_DIR}/test_${name}.py
    WORKING_DIRECTORY ${work})
  # COST: the notebooks and the client take 10-30 s; started first (see tests/server).
  set(cost 0)
  if(name MATCHES "^(notebook|service_notebook|client)$")
    set(cost 15)
  endif()
  set_tests_properties(python_${name} PROPERTIES
    FIXTURES_REQUIRED python_venv
    COST ${cost}
    TIMEOUT 600
    ENVIRONMENT "OTOC_CLI=$<TARGET_FILE:otoc>;OTOC_SOURCE_DIR=${PROJECT_SOURCE_DIR};OTOC_WORK_DIR=${work};PYTHONDONTWRITEBYTECODE=1;MPLBACKEND=Agg${server_env}")
endforeach()
