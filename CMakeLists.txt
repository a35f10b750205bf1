cmake_minimum_required(VERSION 3.25)
project(otoc VERSION 0.1.0 LANGUAGES CXX)

if(CMAKE_SOURCE_DIR STREQUAL CMAKE_BINARY_DIR)
  message(FATAL_ERROR "In-source builds are not supported: use cmake -S . -B build")
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(OTOC_WERROR "Treat compiler warnings as errors" OFF)
option(OTOC_BUILD_TESTS "Build the test suites" ON)
option(OTOC_BUILD_SERVER "Build otoc-server (needs cpp-httplib, spdlog, SQLite)" ON)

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
