// SPDX-License-Identifier: Apache-2.0
// libFuzzer target for skincapd's configuration parser (firmware/skincapd.yml): any bytes must give
// a configuration or an error naming the origin, never crash, throw or hang; what parses must have
// its values inside the documented ranges.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "skincap/firmware/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    auto c = skincap::firmware::parse_config(text, "fuzz.yml");
    if (!c.ok()) {
        if (c.error().message.rfind("fuzz.yml: ", 0) != 0)
            std::abort();
        return 0;
    }
    if (c->trigger.rate_hz < 1 || c->trigger.rate_hz > 240 || c->cameras.buffers < 2 ||
        c->queues.pairs < 1 || c->sim.prerender_frames < 2 ||
        c->cameras.exposure_us * 1e-6 >= 1.0 / c->trigger.rate_hz)
        std::abort();
    return 0;
}
