# SPDX-License-Identifier: Apache-2.0
# Tests of firmware/: the configuration parser, and skincapd itself run in simulation.
skincap_test(test_firmware_config SOURCES test_config.cpp LIBS skincap_firmware_config)
# The panel on real gpio lines: the missing chip named, or (SKINCAP_WITH_GPIOD=OFF) no gpio lines.
skincap_test(test_firmware_panel_lines SOURCES test_panel_lines.cpp LIBS skincap_firmware_board)
# The controller on the sim pipeline in process (the sim lines for the panel). Heavy: it renders
# the scene and runs the pipeline for seconds.
skincap_test(test_controller SOURCES test_controller.cpp LIBS skincap_firmware skincap_firmware_board
             LABELS heavy)
# Also the pipeline's own parts (firmware/src), e.g. the rest failures in the technician's words.
target_include_directories(test_controller PRIVATE ${PROJECT_SOURCE_DIR}/firmware/src)
# skincapd run as a program (with `skincap recv`): host trees only, like the tools' end-to-end tests.
if(NOT CMAKE_CROSSCOMPILING)
  skincap_test(test_skincapd SOURCES test_skincapd.cpp LIBS skincap_core_io skincap_net_wire skincap_net_control_codec yaml-cpp
               nlohmann_json::nlohmann_json LABELS heavy)
  target_compile_definitions(test_skincapd PRIVATE SKINCAPD_BIN="$<TARGET_FILE:skincapd>"
                                                   SKINCAP_BIN="$<TARGET_FILE:skincap>")
  add_dependencies(test_skincapd skincapd skincap)
endif()
