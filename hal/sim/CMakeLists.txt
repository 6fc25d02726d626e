# SPDX-License-Identifier: Apache-2.0
# skincap_hal_sim: the simulated rig (trigger line, trigger, cameras rendering a SceneSource) and
# the sim GPIO lines (RecordingLine, ScriptedInputLine).
# suit_scene_source.cpp and prerendered_source.cpp are the only files that call core's renderer;
# being a static library, only programs that use them link it. sim_board.cpp adds core's scorer.
add_library(skincap_hal_sim STATIC
  src/sim_line.cpp
  src/gpio_lines.cpp
  src/sim_trigger.cpp
  src/sim_camera.cpp
  src/sim_rig.cpp
  src/suit_scene_source.cpp
  src/prerendered_source.cpp
  src/sim_board.cpp
)
target_include_directories(skincap_hal_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_hal_sim PUBLIC skincap_hal skincap_core_sim)
skincap_component(skincap_hal_sim)
