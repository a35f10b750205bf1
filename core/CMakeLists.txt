# The numerical core: models, problems, integrators, Algorithm 1, regimes. No I/O.
find_package(Threads REQUIRED)
add_library(otoc_core
  src/spec.cpp
  src/result.cpp
  src/summary.cpp
  src/validate.cpp
  src/regime.cpp
  src/solve.cpp
  src/simulate.cpp
  src/evaluate.cpp
  src/exact_gradient.cpp
  src/memory.cpp
  src/cost.cpp)
add_library(otoc::core ALIAS otoc_core)
# The exact gradient's sweep at -O3, the rest at -O2 (why: exact_gradient.cpp);
# outside the unity batches, so that the option reaches that file alone.
set_source_files_properties(src/exact_gradient.cpp PROPERTIES
  COMPILE_OPTIONS $<$<CONFIG:Release>:-O3>
  SKIP_UNITY_BUILD_INCLUSION ON)
target_include_directories(otoc_core PUBLIC include PRIVATE src)
target_compile_features(otoc_core PUBLIC cxx_std_20)
target_link_libraries(otoc_core PUBLIC Eigen3::Eigen PRIVATE otoc::flags Threads::Threads)
# L-BFGS-B (method lbfgsb): LBFGSpp, header-only (Debian liblbfgspp-dev).
find_path(LBFGSPP_INCLUDE_DIR LBFGSpp/BFGSMat.h REQUIRED)
target_include_directories(otoc_core SYSTEM PRIVATE ${LBFGSPP_INCLUDE_DIR})
