// SPDX-License-Identifier: Apache-2.0
// tracker_state.yml: a tracker's snapshot (track/tracker.hpp's TrackerSnapshot), so that a
// restarted appliance goes on tracking where the last run stopped.
#pragma once

#include <filesystem>

#include "skincap/core/base/result.hpp"
#include "skincap/core/track/tracker.hpp"

namespace skincap::core {

// OpenCV FileStorage YAML, written atomically (io/file.hpp), so a reader (a restart after
// a crash) sees the old snapshot or the new one, never half of one. Errors name the file and key.
Status save_tracker_snapshot(const std::filesystem::path& file, const TrackerSnapshot& s);
Result<TrackerSnapshot> load_tracker_snapshot(const std::filesystem::path& file);

}  // namespace skincap::core
