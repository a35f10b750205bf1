# Compile options shared by every otoc target, carried by an interface target
# so that each folder's target opts in with one link line.
add_library(otoc_flags INTERFACE)
add_library(otoc::flags ALIAS otoc_flags)
target_compile_features(otoc_flags INTERFACE cxx_std_20)
target_compile_options(otoc_flags INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
  $<$<BOOL:${OTOC_WERROR}>:-Werror>)
# -O2, not CMake's Release default -O3: measured on the paper presets, -O3
# makes Algorithm 1 slower (fig5a 287 ms against 198 ms, the six presets 718
# against 553 ms, otoc bench side by side at load 5). The exact gradient's
# sweep is the exception, compiled at -O3 in a file of its own
# (core/src/exact_gradient.cpp: 0.52 -> 0.29 ms at N = 5,000, the same bits).
target_compile_options(otoc_flags INTERFACE $<$<CONFIG:Release>:-O2>)
# exp() without errno is a pure function, so the compiler can share the
# exponentials that f and L of a logit state both need. No result changes.
target_compile_options(otoc_flags INTERFACE -fno-math-errno)
