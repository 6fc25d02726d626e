# The `skincap` workstation command: one program, one source pair per subcommand.
add_executable(skincap
  skincap/main.cpp
)
target_compile_definitions(skincap PRIVATE SKINCAP_VERSION="${PROJECT_VERSION}")
target_link_libraries(skincap PRIVATE skincap_core CLI11::CLI11 spdlog::spdlog)
skincap_component(skincap)
