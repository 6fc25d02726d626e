// SPDX-License-Identifier: Apache-2.0
// Files that animation software loads (docs/rig-format.md, "Export formats"): the control cage as
// Wavefront OBJ, its animation as a PC2 point cache, the joints as BVH. All written by hand: Debian
// 12 packages no C++ library for any of the three, and each is small and fixed. Every writer is
// atomic (FILE.tmp renamed into place). Lengths in millimetres, in the export frame below.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/result.hpp"

namespace skincap::core {

// The export frame: Y-up, right-handed, millimetres. From skincap's left-camera frame (x right,
// y down, z forward) by a half turn about x: (x, y, z) -> (x, -y, -z). The camera sits at the
// origin looking down -Z, as OpenGL's and the OBJ/BVH importers' Y-up convention has it.
cv::Matx33d camera_to_export();

struct ObjFile {
    std::vector<std::string> comments;  // header lines, without '#'
    std::string object;                 // the `o` name
    std::vector<cv::Point3f> pos;       // [mm]
    std::vector<cv::Point2f> uv;        // per vertex (empty: no vt lines)
    std::vector<std::array<uint32_t, 4>> quads;
    bool smooth = true;  // `s 1`: shade smooth (the cage stands for a smooth surface)
};
Status write_obj(const std::filesystem::path& file, const ObjFile& obj);

// PC2 (3ds Max point cache 2, read by Blender's Mesh Cache modifier, 3ds Max, Houdini, ...):
//   char[12] "POINTCACHE2\0"; int32 version = 1; int32 numPoints; float startFrame;
//   float sampleRate (frames between samples); int32 numSamples; then numSamples * numPoints *
//   float32 x, y, z. Little-endian.
struct PointCache {
    float start_frame = 1.f;
    float sample_rate = 1.f;
    uint32_t points = 0;
    std::vector<std::vector<cv::Point3f>> samples;  // each of `points` positions
};
Status write_pc2(const std::filesystem::path& file, const PointCache& cache);
Result<PointCache> parse_pc2(const std::string& bytes, const std::string& name);
Result<PointCache> read_pc2(const std::filesystem::path& file);

// BVH: HIERARCHY with every joint carrying six channels, Xposition Yposition Zposition Zrotation
// Xrotation Yrotation (degrees), so the skin's stretch between joints is kept: position channels
// are the joint's position in its parent's animated frame (the root's: in the world), OFFSET its
// rest-pose value.
struct BvhJoint {
    std::string name;
    int parent = -1;                   // index; parents precede their children
    cv::Point3d rest_pos_mm;           // world, rest pose
    cv::Matx33d rest_frame;            // world orientation at rest
    cv::Point3d end_site_mm{0, 0, 0};  // leaf joints: End Site offset
};
struct BvhPose {
    cv::Point3d pos_mm;  // world
    cv::Matx33d frame;   // world orientation; the BVH rotation is frame * rest_frame^T
};
// frames[f][j]: pose of joint j in frame f.
Status write_bvh(const std::filesystem::path& file, const std::vector<BvhJoint>& joints,
                 const std::vector<std::vector<BvhPose>>& frames, double frame_time_s);

// R = Rz(z) Rx(x) Ry(y) (BVH's ZXY channel order, intrinsic), angles in degrees; and back.
cv::Vec3d euler_zxy_deg(const cv::Matx33d& r);  // returns (z, x, y)
cv::Matx33d rotation_zxy_deg(const cv::Vec3d& zxy);

}  // namespace skincap::core
