# SPDX-License-Identifier: Apache-2.0
# skincap_hal_panel: the box's panel (push button, status LED and its patterns) on hal's line
# interfaces. No device library: the daemon hands it real lines (hal/gpiod) or sim lines (hal/sim).
add_library(skincap_hal_panel STATIC src/panel.cpp)
target_include_directories(skincap_hal_panel PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_hal_panel PUBLIC skincap_hal)
skincap_component(skincap_hal_panel)
