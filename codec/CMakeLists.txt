# JSON contract (SPEC §5), its JSON Schemas and the paper presets, shared by the
# CLI, the server and Python.
add_library(otoc_codec
  src/codec.cpp
  src/specs.cpp
  src/results.cpp
  src/schema.cpp
  src/provenance.cpp
  src/reader.cpp
  src/presets.cpp
  src/sweep.cpp)
add_library(otoc::codec ALIAS otoc_codec)
target_include_directories(otoc_codec PUBLIC include PRIVATE src ${CMAKE_CURRENT_BINARY_DIR}/generated)
# SHA-256 of a solved spec (provenance.cpp): OpenSSL's libcrypto (Debian libssl-dev).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
target_link_libraries(otoc_codec PUBLIC otoc::core nlohmann_json::nlohmann_json
                      PRIVATE otoc::flags OpenSSL::Crypto)

# The commit results carry (otoc_commit): git's HEAD at configure time, and
# CMake configures again when HEAD or its branch moves, so that a build never
# names a commit it is not. Without a checkout (a Docker build context has no
# .git), -DOTOC_COMMIT=... says it; else it is "unknown".
set(OTOC_COMMIT "" CACHE STRING "The git commit the sources are, when they are not a checkout")
set(OTOC_BUILD_COMMIT "${OTOC_COMMIT}")
if(OTOC_BUILD_COMMIT STREQUAL "")
  set(OTOC_BUILD_COMMIT unknown)
  find_package(Git QUIET)
  if(GIT_FOUND)
    execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse HEAD
                    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                    OUTPUT_VARIABLE head OUTPUT_STRIP_TRAILING_WHITESPACE
                    RESULT_VARIABLE head_status ERROR_QUIET)
    if(head_status EQUAL 0 AND head MATCHES "^[0-9a-f]+$")
      set(OTOC_BUILD_COMMIT ${head})
      execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --path-format=absolute
                              --git-path HEAD --git-path packed-refs
                      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                      OUTPUT_VARIABLE git_files OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      execute_process(COMMAND ${GIT_EXECUTABLE} symbolic-ref -q HEAD
                      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                      OUTPUT_VARIABLE branch OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
      if(branch)
        execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --path-format=absolute
                                --git-path ${branch}
                        WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                        OUTPUT_VARIABLE branch_file OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
        string(APPEND git_files "\n${branch_file}")
      endif()
      string(REPLACE "\n" ";" git_files "${git_files}")
      foreach(f IN LISTS git_files)
        if(EXISTS "${f}")
          set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${f}")
        endif()
      endforeach()
    endif()
  endif()
endif()
configure_file(src/build_info.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/otoc_build_info.hpp @ONLY)
