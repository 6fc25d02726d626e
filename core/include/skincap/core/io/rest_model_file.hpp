// SPDX-License-Identifier: Apache-2.0
// rest_model.yml: the rest model (track/rest_model.hpp) in OpenCV FileStorage YAML, so that a
// restarted appliance resumes without a new rest pose. Errors name the file and the key. A fabric
// closed on itself (MeshTopology::period) has the optional key `grid_period: [u, v]`; absent, open.
#pragma once

#include <filesystem>

#include "skincap/core/base/result.hpp"
#include "skincap/core/track/rest_model.hpp"

namespace skincap::core {

// Written atomically (io/file.hpp): a reader sees the old file or the new one.
Status save_rest_model(const std::filesystem::path& file, const RestModel& model);
Result<RestModel> load_rest_model(const std::filesystem::path& file);

}  // namespace skincap::core
