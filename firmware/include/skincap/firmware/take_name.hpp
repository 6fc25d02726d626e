// SPDX-License-Identifier: Apache-2.0
// Take names: what the pipeline accepts as a take's folder below record_dir (the control channel
// and the panel check with the same rule), and the UTC stamp that names takes started without one.
#pragma once

#include <string>

namespace skincap::firmware {

// 1 to 64 of A-Z a-z 0-9 . _ -, not starting with . _ or -: a plain folder name, never a path.
bool valid_take_name(const std::string& name);
// The current UTC time as 20261221T132025Z.
std::string utc_stamp();

}  // namespace skincap::firmware
