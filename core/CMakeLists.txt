# SPDX-License-Identifier: Apache-2.0
# skincap core, in rooms by subject (README.md; docs/architecture.md): one static library each.
# Standard library, Eigen and OpenCV only; scripts/check-layering.sh checks the includes between
# rooms as these links allow them:
#   base <- track, capture;  base + track <- io;  base + io <- anim, sim.
function(skincap_core_room room)
  cmake_parse_arguments(R "" "" "SOURCES;LINKS" ${ARGN})
  add_library(skincap_core_${room} STATIC ${R_SOURCES})
  target_include_directories(skincap_core_${room} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(skincap_core_${room} PUBLIC ${R_LINKS})
  skincap_component(skincap_core_${room})
endfunction()

# base: Result, the mesh model, the stereo calibration and ground-truth types.
skincap_core_room(base
  SOURCES src/base/result.cpp src/base/mesh.cpp src/base/calibration.cpp
  LINKS Eigen3::Eigen ${SKINCAP_OPENCV_LIBS})
# track: the paper's algorithms and nothing else.
skincap_core_room(track
  SOURCES src/track/xcorner.cpp src/track/lattice.cpp src/track/rest_init.cpp
          src/track/rest_model.cpp src/track/triangulation.cpp src/track/tracker.cpp
          src/track/one_view.cpp src/track/hole_filling.cpp src/track/stereo_calibration.cpp
  LINKS skincap_core_base)
# The per-corner kernels at -O3 where the build optimises: GCC unrolls and vectorises their fixed
# small loops (bench_tracker: 3.10 -> 2.85 ms a frame on this 2-core x86-64), and the results stay
# bit-identical (no fast-math; -ffp-contract=off): the 24 stress seeds' meshes compare equal.
set_source_files_properties(src/track/xcorner.cpp src/track/tracker.cpp src/track/triangulation.cpp
  PROPERTIES COMPILE_OPTIONS "$<$<NOT:$<CONFIG:Debug>>:-O3>")
# capture: pairing the two cameras' frames with the trigger's edges.
skincap_core_room(capture SOURCES src/capture/frame_pairing.cpp LINKS skincap_core_base)
# io: the files (take, calibration, PLY, rest model, tracker state) and the YAML and file helpers
# every writer uses.
skincap_core_room(io
  SOURCES src/io/file.cpp src/io/yaml.cpp src/io/csv.cpp src/io/take.cpp src/io/take_csv.cpp
          src/io/calibration_file.cpp src/io/ply.cpp src/io/vertex_storage.cpp src/io/rest_model_file.cpp
          src/io/tracker_state_file.cpp
  LINKS skincap_core_base skincap_core_track)
# anim: into animation software (rig, joints, subdivision, OBJ/PC2/BVH export, sequences).
skincap_core_room(anim
  SOURCES src/anim/rig.cpp src/anim/joints.cpp src/anim/subdivision.cpp src/anim/export.cpp
          src/anim/sequence.cpp
  LINKS skincap_core_base skincap_core_io)
# sim: the simulated world (the suit scene, its renderer and ground truth), scoring, overlays.
skincap_core_room(sim
  SOURCES src/sim/scene.cpp src/sim/suit_model.cpp src/sim/raster.cpp src/sim/scoring.cpp src/sim/overlay.cpp
  LINKS skincap_core_base skincap_core_io)
