# skincap_core: the paper's algorithms, frame pairing, the mesh model, the take format.
# Standard library, Eigen and OpenCV only (scripts/check-layering.sh checks the includes too).
add_library(skincap_core STATIC
  src/result.cpp
  src/calibration.cpp
  src/take.cpp
  src/take_csv.cpp
  src/take_io.cpp
  src/csv.cpp
  src/scene.cpp
  src/frame_pairing.cpp
  src/hole_filling.cpp
  src/lattice.cpp
  src/mesh.cpp
  src/overlay.cpp
  src/ply.cpp
  src/rest_init.cpp
  src/rest_model.cpp
  src/scoring.cpp
  src/tracker.cpp
  src/tracker_state.cpp
  src/triangulation.cpp
  src/stereo_calibration.cpp
  src/xcorner.cpp
  src/one_view.cpp
  src/rig.cpp
  src/joints.cpp
  src/subdivision.cpp
  src/export.cpp
  src/sequence.cpp
)
target_include_directories(skincap_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_core PUBLIC Eigen3::Eigen ${SKINCAP_OPENCV_LIBS})
skincap_component(skincap_core)
