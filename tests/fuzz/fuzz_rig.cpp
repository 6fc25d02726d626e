// SPDX-License-Identifier: Apache-2.0
// libFuzzer target for the rig and target skeleton files (docs/rig-format.md), parsed from memory
// by OpenCV FileStorage: each must return a value or an Error naming the file, never crash, throw
// or hang; a rig that parses is consistent (one root, parents before children, names unique).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <set>
#include <string>
#include <string_view>

#include "skincap/core/anim/rig.hpp"

namespace {

void check(bool ok) {
    if (!ok)
        std::abort();  // libFuzzer reports it with the input
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    auto rig = skincap::core::parse_rig(text, "fuzz_rig.yml");
    if (!rig.ok()) {
        check(rig.error().message.rfind("fuzz_rig.yml", 0) == 0);
    } else {
        check(!rig->joints.empty());
        std::set<std::string> names;
        size_t roots = 0;
        for (size_t i = 0; i < rig->joints.size(); ++i) {
            const auto& j = rig->joints[i];
            check(names.insert(j.name).second);
            check(j.parent_index < int(i));
            roots += j.parent_index < 0;
            if (j.parent_index >= 0)
                check(rig->joints[size_t(j.parent_index)].name == j.parent);
        }
        check(roots == 1);
    }
    auto target = skincap::core::parse_target_skeleton(text, "fuzz_target.yml");
    if (!target.ok()) {
        check(target.error().message.rfind("fuzz_target.yml", 0) == 0);
    } else {
        check(target->register_names.size() >= 3);
        check(target->names.size() == target->pos_mm.size());
    }
    return 0;
}
