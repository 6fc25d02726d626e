# skincap_core: the paper's algorithms, frame pairing, the mesh model, the take format.
# Standard library, Eigen and OpenCV only (scripts/check-layering.sh checks the includes too).
add_library(skincap_core STATIC
  src/result.cpp
  src/calibration.cpp
  src/take.cpp
  src/scene.cpp
  src/frame_pairing.cpp
)
target_include_directories(skincap_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_core PUBLIC Eigen3::Eigen ${SKINCAP_OPENCV_LIBS})
skincap_component(skincap_core)
