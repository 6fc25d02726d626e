# skincapd, the daemon on the box, and skincap_firmware, its pipeline as a library (the daemon's
# main and the tests link it). Builds on core, hal (and its sim backend), net; libsystemd for
# sd_notify, yaml-cpp for the configuration, spdlog for the journal.

# The configuration parser alone: also built by the fuzz tree.
add_library(skincap_firmware_config STATIC src/config.cpp)
target_include_directories(skincap_firmware_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(skincap_firmware_config PUBLIC skincap_core yaml-cpp)
skincap_component(skincap_firmware_config)
if(SKINCAP_FUZZ)
  return()
endif()

add_library(skincap_firmware STATIC src/pipeline.cpp src/controller.cpp src/take_name.cpp
                                    src/panel_lines.cpp)
# The controller: the control channel's requests (net codec, server) and the panel (hal/panel's
# button and LED, on sim lines or, with SKINCAP_WITH_GPIOD, on real ones).
target_link_libraries(skincap_firmware PUBLIC skincap_firmware_config skincap_hal skincap_hal_sim
                                              skincap_hal_panel skincap_net_udp
                                              skincap_net_control spdlog::spdlog)
skincap_component(skincap_firmware)
if(SKINCAP_WITH_GPIOD)
  # The panel's real lines (src/panel_lines.cpp) and, with libcamera, the hardware backend.
  target_link_libraries(skincap_firmware PUBLIC skincap_hal_gpiod)
  target_compile_definitions(skincap_firmware PRIVATE SKINCAP_HAVE_GPIOD=1)
else()
  target_compile_definitions(skincap_firmware PRIVATE SKINCAP_HAVE_GPIOD=0)
endif()
if(SKINCAP_WITH_LIBCAMERA AND SKINCAP_WITH_GPIOD)
  target_link_libraries(skincap_firmware PUBLIC skincap_hal_libcamera)
  target_compile_definitions(skincap_firmware PRIVATE SKINCAP_HAVE_DEVICES=1)
else()
  target_compile_definitions(skincap_firmware PRIVATE SKINCAP_HAVE_DEVICES=0)
endif()

add_executable(skincapd skincapd.cpp)
target_link_libraries(skincapd PRIVATE skincap_firmware CLI11::CLI11 PkgConfig::SYSTEMD yaml-cpp)
skincap_component(skincapd)
install(TARGETS skincapd RUNTIME DESTINATION bin)
install(FILES skincapd.yml DESTINATION /etc/skincap)
