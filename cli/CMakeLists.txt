add_executable(otoc main.cpp commands.cpp bench.cpp)
target_link_libraries(otoc PRIVATE otoc::codec otoc::flags)
