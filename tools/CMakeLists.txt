# SPDX-License-Identifier: Apache-2.0
# The `skincap` workstation command: one program, one source pair per subcommand.
add_executable(skincap
  skincap/main.cpp
  skincap/cmd_calibrate.cpp
  skincap/cmd_ctl.cpp
  skincap/cmd_export.cpp
  skincap/cmd_reconstruct.cpp
  skincap/cmd_recv.cpp
  skincap/cmd_score.cpp
  skincap/cmd_sim.cpp
  skincap/cmd_stream.cpp
)
target_compile_definitions(skincap PRIVATE SKINCAP_VERSION="${PROJECT_VERSION}")
target_link_libraries(skincap PRIVATE skincap_core_track skincap_core_io skincap_core_anim
                                      skincap_core_sim skincap_hal skincap_hal_sim skincap_net_udp
                                      skincap_net_control CLI11::CLI11 spdlog::spdlog
                                      nlohmann_json::nlohmann_json)
skincap_component(skincap)
