cmake_minimum_required(VERSION 3.25)
project(otoc VERSION 0.2.0 LANGUAGES CXX)

if(CMAKE_SOURCE_DIR STREQUAL CMAKE_BINARY_DIR)
  message(FATAL_ERROR "In-source builds are not supported: use cmake -S . -B build")
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(OTOC_WERROR "Treat compiler warnings as errors" OFF)
option(OTOC_BUILD_TESTS "Build the test suites" ON)
option(OTOC_BUILD_SERVER "Build otoc-server (needs cpp-httplib, spdlog, SQLite)" ON)
option(OTOC_BUILD_PYTHON "Build the Python extension otoc._otoc (needs pybind11, python3-dev)" ON)

# Unity builds (OTOC_UNITY) for the targets whose files compile together: each target's
# files in batches of 8, so that the heavy headers (Eigen, nlohmann/json, doctest) are
# parsed and their templates instantiated once per batch instead of once per file; those
# targets then take about half the CPU in a build from scratch, what `make test` and CI
# do (twice). The server library and its tests are left out: their files define helpers
# of the same names in anonymous namespaces. With a compiler launcher such as ccache
# (incremental developer builds) the default is off: a change recompiles one file and the
# cache works per file.
if(CMAKE_CXX_COMPILER_LAUNCHER)
  set(otoc_unity_default OFF)
else()
  set(otoc_unity_default ON)
endif()
option(OTOC_UNITY "Unity builds of the core, codec, CLI and their tests" ${otoc_unity_default})

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(PkgConfig REQUIRED)

include(cmake/flags.cmake)

add_subdirectory(core)
add_subdirectory(codec)
add_subdirectory(cli)
if(OTOC_BUILD_SERVER AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/server/CMakeLists.txt)
  add_subdirectory(server)
endif()

if(OTOC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# After enable_testing(): python/ adds its tests (tests/python) too.
if(OTOC_BUILD_PYTHON AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/python/CMakeLists.txt)
  add_subdirectory(python)
endif()

if(OTOC_UNITY)
  foreach(t otoc_core otoc_codec otoc otoc_core_tests otoc_codec_tests)
    if(TARGET ${t})
      set_target_properties(${t} PROPERTIES UNITY_BUILD ON)
    endif()
  endforeach()
endif()
