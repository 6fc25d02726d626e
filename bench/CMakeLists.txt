# SPDX-License-Identifier: Apache-2.0
# Google Benchmark programs: built by the test command, run on demand (README, "Benchmarks").
#   skincap_bench(<name> SOURCES ... LIBS ...)
function(skincap_bench name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE ${B_LIBS} benchmark::benchmark_main)
  skincap_component(${name})
endfunction()
# Mirrors the components: bench/<component>/<room>/bench_<subject>.cpp.
skincap_bench(bench_xcorner SOURCES core/track/bench_xcorner.cpp LIBS skincap_core_track skincap_core_sim)
skincap_bench(bench_tracker SOURCES core/track/bench_tracker.cpp LIBS skincap_core_track skincap_core_sim)
skincap_bench(bench_hole_filling SOURCES core/track/bench_hole_filling.cpp LIBS skincap_core_track skincap_core_sim)
skincap_bench(bench_one_view SOURCES core/track/bench_one_view.cpp LIBS skincap_core_track)
skincap_bench(bench_render SOURCES core/sim/bench_render.cpp LIBS skincap_core_sim)
skincap_bench(bench_take_write SOURCES core/io/bench_take_write.cpp LIBS skincap_core_io skincap_core_sim)
skincap_bench(bench_wire SOURCES net/wire/bench_wire.cpp LIBS skincap_net_wire skincap_core_sim)
skincap_bench(bench_sim_rig SOURCES hal/sim/bench_sim_rig.cpp LIBS skincap_hal skincap_hal_sim)
# The trigger's line driver (hal's backend) on a sim line: no libgpiod needed.
skincap_bench(bench_gpiod_jitter SOURCES hal/gpiod/bench_gpiod_jitter.cpp LIBS skincap_hal skincap_hal_sim)
