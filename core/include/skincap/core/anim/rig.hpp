// SPDX-License-Identifier: Apache-2.0
// Rig files (docs/rig-format.md): which lattice corners are the skeleton's joints (paper section
// 6.6) and their parent hierarchy; and target skeletons, the joint positions of an animated model
// that a capture is registered and scaled to (section 7.2). Both OpenCV FileStorage YAML.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::core {

struct RigJoint {
    std::string name;
    std::string parent;  // empty for the root
    int parent_index = -1;
    // The corner: by grid coordinates, or the corner whose rest-pose projection in frame 0's left
    // image is nearest this pixel.
    bool by_pixel = false;
    cv::Point2i uv{0, 0};
    cv::Point2d pixel_px{0, 0};
};

struct Rig {
    std::string name;              // optional `name:`; empty if absent
    std::vector<RigJoint> joints;  // in file order; parents come before their children
};

// Parses rig YAML from memory; `file` names it in errors. Refuses unknown keys, duplicate or empty
// names, unknown parents, cycles, more or fewer than one root, and a joint with both or neither of
// `uv` and `pixel`. Joints are reordered so that a parent precedes its children (stable otherwise).
Result<Rig> parse_rig(std::string_view text, const std::string& file);
Result<Rig> read_rig(const std::filesystem::path& file);

struct TargetSkeleton {
    std::vector<std::string> names;           // joints of the target, file order
    std::vector<cv::Point3d> pos_mm;          // their positions, export frame [mm]
    std::vector<std::string> register_names;  // joints that register the capture (>= 3)
    std::string scale_from, scale_to;         // the two joints whose distance gives the scale
};

// Parses a target skeleton (docs/rig-format.md, "Target skeleton"). Names are checked against a rig
// by the caller (export_sequence), since the file stands alone.
Result<TargetSkeleton> parse_target_skeleton(std::string_view text, const std::string& file);
Result<TargetSkeleton> read_target_skeleton(const std::filesystem::path& file);

}  // namespace skincap::core
