# SPDX-License-Identifier: Apache-2.0
# skincap_hal_libcamera: the IMX296 cameras through libcamera (Debian 12: 0.0.3), and
# skincap-camcheck, which lists the cameras and opens one (the no-camera path is a ctest).
add_library(skincap_hal_libcamera STATIC src/libcamera_camera.cpp)
target_include_directories(skincap_hal_libcamera PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_hal_libcamera PUBLIC skincap_hal PRIVATE PkgConfig::LIBCAMERA)
skincap_component(skincap_hal_libcamera)

add_executable(skincap-camcheck tools/camcheck.cpp)
target_link_libraries(skincap-camcheck PRIVATE skincap_hal_libcamera)
skincap_component(skincap-camcheck)
