# SPDX-License-Identifier: Apache-2.0
# Tests of tools/.
# Runs the built `skincap calibrate` on the sample pairs and reads calib.yml back.
skincap_test(test_tools_calibrate SOURCES test_calibrate.cpp LIBS skincap_core_io skincap_core_sim LABELS heavy)
target_compile_definitions(test_tools_calibrate PRIVATE SKINCAP_BIN="$<TARGET_FILE:skincap>")
add_dependencies(test_tools_calibrate skincap)
# Runs the built `skincap sim` (renders full-size frames) and reads the take back.
skincap_test(test_tools_sim SOURCES test_sim.cpp LIBS skincap_core_io skincap_core_sim LABELS heavy)
target_compile_definitions(test_tools_sim PRIVATE SKINCAP_BIN="$<TARGET_FILE:skincap>")
add_dependencies(test_tools_sim skincap)
# `skincap sim --scenario stress`: two seeds of 8 frames, each rendered twice, byte for byte equal.
# It starts the built program itself: host trees only.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME sim_stress_determinism
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sim_stress_determinism.sh $<TARGET_FILE:skincap>
                   ${CMAKE_CURRENT_BINARY_DIR}/sim_stress_determinism 8)
  set_tests_properties(sim_stress_determinism PROPERTIES TIMEOUT 300)
  # Stress seed 38 loses the whole lattice behind its occluder: it must stay lost, not come back
  # two squares over (sim, reconstruct and score, 56 frames).
  add_test(NAME stress_lost_lattice
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/stress_lost_lattice.sh $<TARGET_FILE:skincap>
                   ${CMAKE_CURRENT_BINARY_DIR}/stress_lost_lattice)
  set_tests_properties(stress_lost_lattice PROPERTIES TIMEOUT 600)
endif()
# Runs `skincap sim`, `reconstruct` and `score` end to end on a small simulated take.
skincap_test(test_tools_reconstruct SOURCES test_reconstruct.cpp LIBS skincap_core_io skincap_core_sim LABELS heavy)
target_compile_definitions(test_tools_reconstruct PRIVATE SKINCAP_BIN="$<TARGET_FILE:skincap>")
add_dependencies(test_tools_reconstruct skincap)
# Runs `skincap stream` and `skincap recv` concurrently over 127.0.0.1 and compares the PLY frames.
# It starts the built programs itself, which a cross build can only do through the emulator: host
# trees only.
if(NOT CMAKE_CROSSCOMPILING)
  skincap_test(test_tools_recv_stream SOURCES test_recv_stream.cpp
               LIBS skincap_core_io nlohmann_json::nlohmann_json Threads::Threads)
  target_compile_definitions(test_tools_recv_stream PRIVATE SKINCAP_BIN="$<TARGET_FILE:skincap>")
  add_dependencies(test_tools_recv_stream skincap)
endif()
# Runs `skincap sim`, `reconstruct` and `export`, and reads the OBJ with meshio (python3-meshio).
skincap_test(test_tools_export SOURCES test_export.cpp LIBS skincap_core_anim skincap_core_sim LABELS heavy)
target_compile_definitions(test_tools_export PRIVATE SKINCAP_BIN="$<TARGET_FILE:skincap>")
add_dependencies(test_tools_export skincap)
# The exported files in a real importer: Blender, headless. Registered only where Blender is
# installed (scripts/install-deps.sh installs it on the host) and the tree runs natively.
find_program(SKINCAP_BLENDER blender)
if(SKINCAP_BLENDER AND NOT CMAKE_CROSSCOMPILING)
  skincap_test(test_tools_export_blender SOURCES test_export_blender.cpp LIBS skincap_core_io skincap_core_anim
               LABELS heavy)
  target_compile_definitions(test_tools_export_blender PRIVATE SKINCAP_BIN="$<TARGET_FILE:skincap>"
                             SKINCAP_BLENDER="${SKINCAP_BLENDER}")
  add_dependencies(test_tools_export_blender skincap)
elseif(NOT CMAKE_CROSSCOMPILING)
  message(STATUS "test_tools_export_blender skipped: no blender found (apt-get install blender)")
endif()
# `skincap ctl` against a stand-in box (ctl_test_server: a real ControlServer with a scripted
# handler serving a folder of takes): output, exit codes, fetch. Starts programs: host trees only.
if(NOT CMAKE_CROSSCOMPILING)
  add_executable(ctl_test_server ctl_test_server.cpp)
  target_link_libraries(ctl_test_server PRIVATE skincap_net_control)
  skincap_component(ctl_test_server)
  skincap_test(test_tools_ctl SOURCES test_ctl.cpp
               LIBS nlohmann_json::nlohmann_json Threads::Threads)
  target_compile_definitions(test_tools_ctl PRIVATE SKINCAP_BIN="$<TARGET_FILE:skincap>"
                             CTL_SERVER_BIN="$<TARGET_FILE:ctl_test_server>")
  add_dependencies(test_tools_ctl skincap ctl_test_server)
endif()
