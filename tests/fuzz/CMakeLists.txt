# SPDX-License-Identifier: Apache-2.0
# libFuzzer targets for every parser of outside input (takes, configs, datagrams). Built by the `fuzz`
# preset (clang); each runs a bounded number of executions as a test, longer on demand:
#   build/fuzz/tests/fuzz/<target> -max_total_time=600 <corpus-dir>
#   skincap_fuzz(<name> SOURCES ... LIBS ... [RUNS n])
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "SKINCAP_FUZZ needs clang (Debian packages clang, libclang-rt-14-dev): use the fuzz preset")
endif()
function(skincap_fuzz name)
  cmake_parse_arguments(F "" "RUNS" "SOURCES;LIBS" ${ARGN})
  if(NOT F_RUNS)
    set(F_RUNS 20000)
  endif()
  add_executable(${name} ${F_SOURCES})
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  skincap_component(${name})
  set(corpus ${CMAKE_CURRENT_BINARY_DIR}/${name}.corpus)
  file(MAKE_DIRECTORY ${corpus})
  # -seed fixes libFuzzer's mutations so a run is repeatable.
  add_test(NAME ${name} COMMAND ${name} -runs=${F_RUNS} -seed=1 -max_len=65536 ${corpus}
           ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
endfunction()

skincap_fuzz(fuzz_ply SOURCES fuzz_ply.cpp LIBS skincap_core_io)
skincap_fuzz(fuzz_take SOURCES fuzz_take.cpp LIBS skincap_core_io RUNS 20000)
# Stream recordings (docs/stream-recording.md), read by `skincap recv --replay`.
skincap_fuzz(fuzz_stream_recording SOURCES fuzz_stream_recording.cpp LIBS skincap_net_wire)
# Seeds: tests/net/wire_capture_writer corpus tests/fuzz/corpus/fuzz_wire (real datagrams;
# periodic_keyframe.bin is its last, the keyframe of a sleeve closed on itself).
skincap_fuzz(fuzz_wire SOURCES fuzz_wire.cpp LIBS skincap_net_wire)
# Rig and target skeleton files (docs/rig-format.md), read by `skincap export`.
skincap_fuzz(fuzz_rig SOURCES fuzz_rig.cpp LIBS skincap_core_anim)
# skincapd's configuration (firmware/skincapd.yml), read at every start of the box.
skincap_fuzz(fuzz_daemon_config SOURCES fuzz_daemon_config.cpp LIBS skincap_firmware_config)
# Control channel frames (docs/control-protocol.md): the box's request decoder (and the
# workstation's reply and hello decoders). Seeds are MAC'd with the fuzzer's key and challenge.
skincap_fuzz(fuzz_control_request SOURCES fuzz_control_request.cpp LIBS skincap_net_control_codec PkgConfig::SODIUM)
