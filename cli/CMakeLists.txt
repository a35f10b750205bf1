find_package(Threads REQUIRED)
add_executable(otoc main.cpp commands.cpp bench.cpp sweep.cpp)
target_link_libraries(otoc PRIVATE otoc::codec otoc::flags Threads::Threads)
