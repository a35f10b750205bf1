# Compile options shared by every otoc target, carried by an interface target
# so that each folder's target opts in with one link line.
add_library(otoc_flags INTERFACE)
add_library(otoc::flags ALIAS otoc_flags)
target_compile_features(otoc_flags INTERFACE cxx_std_20)
target_compile_options(otoc_flags INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
  $<$<BOOL:${OTOC_WERROR}>:-Werror>)
# -O2, not CMake's Release default -O3: measured on the paper presets, -O3
# makes the awareness solves ~30% slower (fig5a 220 ms against 168 ms).
target_compile_options(otoc_flags INTERFACE $<$<CONFIG:Release>:-O2>)
# exp() without errno is a pure function, so the compiler can share the
# exponentials that f and L of a logit state both need. No result changes.
target_compile_options(otoc_flags INTERFACE -fno-math-errno)
