find_package(Threads REQUIRED)
add_executable(otoc main.cpp commands.cpp bench.cpp sweep.cpp)
target_link_libraries(otoc PRIVATE otoc::codec otoc::flags Threads::Threads)
# otoc bench's bound-heavy cases, read from the source tree (the bench says so
# when the file is not there; --bound-heavy-data names another).
target_compile_definitions(otoc PRIVATE
  OTOC_BOUND_HEAVY_JSON="${PROJECT_SOURCE_DIR}/tests/core/data/bound_heavy.json")
