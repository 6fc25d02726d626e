# SPDX-License-Identifier: Apache-2.0
# Compile options for project code only (third-party headers come in through imported targets,
# which CMake treats as system headers, so -Werror never fires on them).
add_library(skincap_options INTERFACE)
target_compile_options(skincap_options INTERFACE
  -Wall -Wextra -Wpedantic -Werror
  # Host and ARM must compute the same floating-point results: no fused multiply-add contraction.
  -ffp-contract=off)

if(SKINCAP_SANITIZE)
  # GCC 12's -Wmaybe-uninitialized misfires inside libstdc++ (<regex>, <functional>) once the
  # sanitizers' instrumentation changes inlining at -O1; the sanitizers themselves check the real thing.
  target_compile_options(skincap_options INTERFACE
    -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
    -Wno-maybe-uninitialized)
  target_link_options(skincap_options INTERFACE -fsanitize=address,undefined)
endif()

# skincap_component(<target> ...): applies the options to one of our targets.
function(skincap_component target)
  target_link_libraries(${target} PRIVATE skincap_options)
endfunction()

if(SKINCAP_FUZZ)
  # Coverage instrumentation for the libraries under test too, not only the fuzz entry points.
  target_compile_options(skincap_options INTERFACE
    -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  target_link_options(skincap_options INTERFACE -fsanitize=address,undefined)
endif()
