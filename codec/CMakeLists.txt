# JSON contract (SPEC §5) and the paper presets, shared by the CLI and the server.
add_library(otoc_codec
  src/codec.cpp
  src/reader.cpp
  src/presets.cpp
  src/sweep.cpp)
add_library(otoc::codec ALIAS otoc_codec)
target_include_directories(otoc_codec PUBLIC include PRIVATE src)
target_link_libraries(otoc_codec PUBLIC otoc::core nlohmann_json::nlohmann_json PRIVATE otoc::flags)
