# SPDX-License-Identifier: Apache-2.0
# skincapd, the daemon on the box, and skincap_firmware, its pipeline as a library (the daemon's
# main and the tests link it). Builds on core, hal (the board: sim or devices), net; libsystemd for
# sd_notify, yaml-cpp for the configuration, spdlog for the journal.

# The configuration parser alone: also built by the fuzz tree.
add_library(skincap_firmware_config STATIC src/config.cpp)
target_include_directories(skincap_firmware_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_firmware_config PUBLIC skincap_core_base yaml-cpp)
skincap_component(skincap_firmware_config)
if(SKINCAP_FUZZ)
  return()
endif()

# The pipeline on a hal::Board, cut along its concerns: rest capture, take recorder, state store,
# health. The controller: the control channel's requests (net codec, server) and the panel (hal/panel's
# button and LED, on any hal::InputLine and OutputLine: the board library opens the real ones).
add_library(skincap_firmware STATIC
  src/pipeline.cpp
  src/pipeline_stats.cpp
  src/health.cpp
  src/rest_capture.cpp
  src/take_recorder.cpp
  src/state_store.cpp
  src/controller.cpp
  src/take_name.cpp
)
target_link_libraries(skincap_firmware PUBLIC skincap_firmware_config skincap_core_track skincap_core_io
                                              skincap_hal skincap_hal_panel
                                              skincap_net_udp skincap_net_control spdlog::spdlog)
skincap_component(skincap_firmware)

# The one place the devices are chosen (board/): the configuration -> a hal::Board (sim, or the
# devices when both device backends are built), and the panel's real gpio lines (with gpiod).
add_library(skincap_firmware_board STATIC board/make_board.cpp board/panel_lines.cpp)
target_include_directories(skincap_firmware_board PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/board/include)
target_link_libraries(skincap_firmware_board PUBLIC skincap_firmware_config skincap_hal_sim
                                             skincap_hal_panel PRIVATE spdlog::spdlog)
skincap_component(skincap_firmware_board)
if(SKINCAP_WITH_GPIOD)
  target_link_libraries(skincap_firmware_board PRIVATE skincap_hal_gpiod)
  target_compile_definitions(skincap_firmware_board PRIVATE SKINCAP_HAVE_GPIOD=1)
else()
  target_compile_definitions(skincap_firmware_board PRIVATE SKINCAP_HAVE_GPIOD=0)
endif()
if(SKINCAP_WITH_LIBCAMERA AND SKINCAP_WITH_GPIOD)
  target_link_libraries(skincap_firmware_board PRIVATE skincap_hal_device)
  target_compile_definitions(skincap_firmware_board PRIVATE SKINCAP_HAVE_DEVICES=1)
else()
  target_compile_definitions(skincap_firmware_board PRIVATE SKINCAP_HAVE_DEVICES=0)
endif()

add_executable(skincapd skincapd.cpp)
target_link_libraries(skincapd PRIVATE skincap_firmware skincap_firmware_board CLI11::CLI11 PkgConfig::SYSTEMD yaml-cpp)
skincap_component(skincapd)
install(TARGETS skincapd RUNTIME DESTINATION bin)
install(FILES skincapd.yml DESTINATION /etc/skincap)
