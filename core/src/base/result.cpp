// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/base/result.hpp"

#include <cstdio>
#include <cstdlib>

namespace skincap {

void result_misuse(const char* what) {
    std::fprintf(stderr, "skincap: %s (a bug in the caller)\n", what);
    std::abort();
}

const char* errc_name(Errc code) {
    switch (code) {
        case Errc::invalid_argument:
            return "invalid argument";
        case Errc::not_found:
            return "not found";
        case Errc::io_error:
            return "I/O error";
        case Errc::parse_error:
            return "parse error";
        case Errc::not_supported:
            return "not supported";
        case Errc::timeout:
            return "timeout";
        case Errc::unavailable:
            return "unavailable";
        case Errc::internal:
            return "internal error";
    }
    return "unknown error";
}

}  // namespace skincap
