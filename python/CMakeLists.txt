# The Python extension otoc._otoc (pybind11 over the core and the codec). Built
# with the rest of the tree, on the same objects of otoc_core and otoc_codec,
# and by the package's own build (python/setup.py) through this same file.
#
# Debian's interpreter, where Debian's NumPy, pandas and pybind11 are: a
# python3 found first on PATH (pyenv, a venv of another Python) has none of
# them. Give -DPython_EXECUTABLE=... for another one (setup.py passes its own).
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter of the otoc extension")
endif()
find_package(Python 3.9 COMPONENTS Interpreter Development.Module QUIET)
find_package(pybind11 2.10 CONFIG QUIET)
if(NOT Python_FOUND OR NOT pybind11_FOUND)
  message(WARNING "otoc: the Python extension and its tests are left out: "
                  "no Python development files or no pybind11 (scripts/setup.sh --test installs "
                  "python3-dev and pybind11-dev)")
  return()
endif()

# NO_EXTRAS: no link-time optimisation (the numerics are in the core, compiled as
# everywhere else) and a quicker link.
pybind11_add_module(otoc_python MODULE NO_EXTRAS src/module.cpp src/watch.cpp)
set_target_properties(otoc_python PROPERTIES OUTPUT_NAME _otoc
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_link_libraries(otoc_python PRIVATE otoc::codec otoc::flags)
# pybind11's headers are not -Wshadow/-Wconversion clean: included as system headers.
target_include_directories(otoc_python SYSTEM PRIVATE ${pybind11_INCLUDE_DIRS})
# The static libraries linked into a shared module need position-independent
# code; the executables link the same objects. Their symbols stay inside the
# module (not exported, so they cannot clash with another extension's).
set_target_properties(otoc_core otoc_codec PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_options(otoc_python PRIVATE -Wl,--exclude-libs,ALL)

if(OTOC_BUILD_TESTS)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tests/python ${CMAKE_BINARY_DIR}/tests/python)
endif()
