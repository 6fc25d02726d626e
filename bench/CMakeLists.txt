# Google Benchmark programs: built by the test command, run on demand (README, "Benchmarks").
#   skincap_bench(<name> SOURCES ... LIBS ...)
function(skincap_bench name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE ${B_LIBS} benchmark::benchmark_main)
  skincap_component(${name})
endfunction()
