# SPDX-License-Identifier: Apache-2.0
# Finds skincap's dependencies. A missing one stops configuration with the Debian package to install;
# scripts/install-deps.sh installs them all.
find_package(PkgConfig QUIET)

macro(skincap_need found what debian)
  if(NOT ${found})
    message(FATAL_ERROR "skincap needs ${what}: install Debian package ${debian} "
                        "(or run scripts/install-deps.sh)")
  endif()
endmacro()

find_package(Threads REQUIRED)

find_package(OpenCV 4.6 QUIET COMPONENTS core imgproc imgcodecs calib3d video features2d)
skincap_need(OpenCV_FOUND "OpenCV 4.6 (core imgproc imgcodecs calib3d video features2d)" libopencv-dev)

find_package(Eigen3 3.4 QUIET NO_MODULE)
skincap_need(Eigen3_FOUND "Eigen 3.4" libeigen3-dev)

find_package(Boost 1.74 QUIET)
skincap_need(Boost_FOUND "Boost 1.74 headers (Asio)" libboost-dev)

find_package(CLI11 QUIET CONFIG)
skincap_need(CLI11_FOUND "CLI11" libcli11-dev)

find_package(yaml-cpp QUIET CONFIG)
skincap_need(yaml-cpp_FOUND "yaml-cpp" libyaml-cpp-dev)

find_package(spdlog QUIET CONFIG)
skincap_need(spdlog_FOUND "spdlog" libspdlog-dev)

# Also in the fuzz tree: the control channel's codec (net/, docs/control-protocol.md) parses JSON.
find_package(nlohmann_json 3.10 QUIET CONFIG)
skincap_need(nlohmann_json_FOUND "nlohmann-json 3.10 (skincap recv's JSON summary, the control channel)" nlohmann-json3-dev)

skincap_need(PKG_CONFIG_FOUND "pkg-config" pkg-config)
# HMAC-SHA-256 and random challenges of the control channel; also in the fuzz tree (its codec).
pkg_check_modules(SODIUM QUIET IMPORTED_TARGET libsodium>=1.0.18)
skincap_need(SODIUM_FOUND "libsodium 1.0.18 (the control channel's HMAC-SHA-256)" libsodium-dev)
pkg_check_modules(SYSTEMD QUIET IMPORTED_TARGET libsystemd)
skincap_need(SYSTEMD_FOUND "libsystemd" libsystemd-dev)

if(SKINCAP_WITH_GPIOD)
  pkg_check_modules(GPIOD QUIET IMPORTED_TARGET libgpiod>=1.6)
  skincap_need(GPIOD_FOUND "libgpiod 1.6 (v1 API), or configure with -DSKINCAP_WITH_GPIOD=OFF" libgpiod-dev)
  if(GPIOD_VERSION VERSION_GREATER_EQUAL 2.0)
    message(FATAL_ERROR "libgpiod ${GPIOD_VERSION} found; the gpiod backend is written for the v1 API "
                        "(Debian 12's libgpiod-dev 1.6)")
  endif()
endif()

if(SKINCAP_WITH_LIBCAMERA)
  pkg_check_modules(LIBCAMERA QUIET IMPORTED_TARGET libcamera)
  skincap_need(LIBCAMERA_FOUND "libcamera, or configure with -DSKINCAP_WITH_LIBCAMERA=OFF" libcamera-dev)
endif()

if(SKINCAP_BUILD_TESTS)
  find_package(GTest QUIET CONFIG)
  skincap_need(GTest_FOUND "GoogleTest and GoogleMock" "libgtest-dev libgmock-dev")
endif()
if(SKINCAP_BUILD_BENCH)
  find_package(benchmark QUIET CONFIG)
  skincap_need(benchmark_FOUND "Google Benchmark" libbenchmark-dev)
endif()

# Eigen, Boost and OpenCV headers are third-party: their warnings never fail our build.
set(SKINCAP_OPENCV_LIBS opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d opencv_video opencv_features2d)
