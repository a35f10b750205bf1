# The numerical core: models, problems, integrators, Algorithm 1, regimes. No I/O.
add_library(otoc_core
  src/spec.cpp
  src/result.cpp
  src/summary.cpp
  src/validate.cpp
  src/regime.cpp
  src/solve.cpp
  src/simulate.cpp
  src/evaluate.cpp)
add_library(otoc::core ALIAS otoc_core)
target_include_directories(otoc_core PUBLIC include PRIVATE src)
target_compile_features(otoc_core PUBLIC cxx_std_20)
target_link_libraries(otoc_core PUBLIC Eigen3::Eigen PRIVATE otoc::flags)
