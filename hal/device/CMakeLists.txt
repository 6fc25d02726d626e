# SPDX-License-Identifier: Apache-2.0
# skincap_hal_device: the box's devices as a hal::Board (libcamera cameras, gpiod trigger line).
add_library(skincap_hal_device STATIC src/device_board.cpp)
target_include_directories(skincap_hal_device PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_hal_device PUBLIC skincap_hal PRIVATE skincap_hal_libcamera
                                                                  skincap_hal_gpiod)
skincap_component(skincap_hal_device)
