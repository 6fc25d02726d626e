// SPDX-License-Identifier: Apache-2.0
// A reconstructed sequence (the PLY folder of `skincap reconstruct` or `skincap recv`) read whole
// and exported for animation software (`skincap export`, docs/rig-format.md): the cage as OBJ + PC2
// with a per-frame state file, its Catmull-Clark preview, and the rig's joints as BVH, optionally
// registered and scaled to a target skeleton (paper 7.2).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/anim/joints.hpp"
#include "skincap/core/anim/rig.hpp"
#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::core {

// State written for a vertex in the frames before it joined the lattice (the tracker adds corners
// as they come into view); its position there is its first known one.
constexpr uint8_t kStateAbsent = 4;

struct MeshSequence {
    std::vector<std::filesystem::path> files;           // frame_NNNNNN.ply, frame order
    std::shared_ptr<const MeshTopology> rest_topology;  // frame 0's
    std::shared_ptr<const MeshTopology> topology;  // the last frame's: every vertex of the take
    std::vector<std::vector<cv::Point3f>> pos_mm;  // [frame][vertex], left-camera frame [mm]
    std::vector<std::vector<uint8_t>> state;       // [frame][vertex]: VertexState or absent
    std::vector<int64_t> capture_ns;               // per frame (0 if unknown)
};

using ProgressFn = std::function<void(size_t done, size_t total)>;

// Reads DIR/frame_NNNNNN.ply, numbered from 0 without gaps. Each frame must carry the vertices of
// the one before, in the same order with the same grid coordinates (more may follow). Errors name
// the file: none found, a gap, a frame index that does not match its name, a changed topology.
Result<MeshSequence> read_ply_sequence(const std::filesystem::path& dir,
                                       const ProgressFn& progress = {});

// Frame rate from the capture times: 1 / median interval [Hz]; 0 if they are missing.
double frame_rate_hz(const MeshSequence& seq);

struct ExportOptions {
    std::string name = "take";  // base name of every file and the OBJ object
    double fps = 0;             // frame rate [Hz], > 0
    bool cage = true;           // NAME.obj, NAME.pc2, NAME.states.csv
    bool subdivision = true;    // NAME.subd.obj, NAME.subd.pc2
    int subdivision_levels = 2;
    bool bvh = true;  // NAME.bvh, NAME.joints.csv
    std::optional<TargetSkeleton> target;
    std::string target_file;  // names it in errors
};

struct ExportResult {
    std::vector<std::filesystem::path> files;
    size_t cage_vertices = 0, cage_quads = 0, subdivided_vertices = 0;
    double scale = 1;  // applied to the capture (target skeleton), 1 without one
    // Similarity applied after the axis change: p_out = scale * rotation * p + translation_mm.
    cv::Matx33d rotation = cv::Matx33d::eye();
    cv::Vec3d translation_mm{0, 0, 0};
};

// Writes the chosen files into out_dir (which must exist), each atomically, plus NAME.export.yml
// with the metadata (take, frames, rate, units, axes, transform). rest_left_px: per vertex of the
// rest topology, its projection in frame 0's left image (for rig joints given by pixel; may be
// empty).
Result<ExportResult> export_sequence(const MeshSequence& seq, const Rig& rig,
                                     const std::string& rig_file,
                                     const std::vector<cv::Point2f>& rest_left_px,
                                     const ExportOptions& opts,
                                     const std::filesystem::path& out_dir,
                                     const ProgressFn& progress = {});

}  // namespace skincap::core
