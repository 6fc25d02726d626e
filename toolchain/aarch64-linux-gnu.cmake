# SPDX-License-Identifier: Apache-2.0
# Cross-compiles skincap for 64-bit ARM (Raspberry Pi 5 / CM4 class boards) with Debian's
# g++-aarch64-linux-gnu against the arm64 sysroot made by toolchain/make-sysroot.sh. Tests run under
# qemu-user: CMAKE_CROSSCOMPILING_EMULATOR makes ctest execute the ARM binaries for real.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

if(NOT SKINCAP_SYSROOT)
  if(DEFINED ENV{SKINCAP_SYSROOT})
    set(SKINCAP_SYSROOT "$ENV{SKINCAP_SYSROOT}")
  else()
    set(SKINCAP_SYSROOT "/var/cache/skincap/sysroot-arm64-bookworm")
  endif()
endif()
if(NOT EXISTS "${SKINCAP_SYSROOT}/.skincap-sysroot")
  message(FATAL_ERROR "No arm64 sysroot at ${SKINCAP_SYSROOT}: run scripts/install-deps.sh --arm64 "
                      "(Debian packages g++-aarch64-linux-gnu, qemu-user, mmdebstrap)")
endif()
# Try-compile projects must see the same sysroot.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES SKINCAP_SYSROOT)

set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_SYSROOT "${SKINCAP_SYSROOT}")
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH "${SKINCAP_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# pkg-config (libcamera, libgpiod, libsystemd) must read the sysroot's .pc files only.
set(ENV{PKG_CONFIG_SYSROOT_DIR} "${SKINCAP_SYSROOT}")
set(ENV{PKG_CONFIG_LIBDIR}
    "${SKINCAP_SYSROOT}/usr/lib/aarch64-linux-gnu/pkgconfig:${SKINCAP_SYSROOT}/usr/share/pkgconfig")

# Libraries that libraries need (BLAS under OpenCV, ...) are found through the sysroot at link time.
set(CMAKE_EXE_LINKER_FLAGS_INIT "-Wl,-rpath-link,${SKINCAP_SYSROOT}/usr/lib/aarch64-linux-gnu")
set(CMAKE_SHARED_LINKER_FLAGS_INIT "-Wl,-rpath-link,${SKINCAP_SYSROOT}/usr/lib/aarch64-linux-gnu")

# -L points qemu's loader at the sysroot's glibc and libraries only. Never also install arm64
# multiarch libraries on the host: two glibc builds would mix and the guest hangs.
find_program(SKINCAP_QEMU qemu-aarch64)
if(NOT SKINCAP_QEMU)
  message(FATAL_ERROR "qemu-aarch64 not found: install Debian package qemu-user")
endif()
# A hung guest does not answer SIGTERM; `timeout -s KILL` ends it whatever state it is in.
set(CMAKE_CROSSCOMPILING_EMULATOR "timeout;-s;KILL;600;${SKINCAP_QEMU};-L;${SKINCAP_SYSROOT}")
