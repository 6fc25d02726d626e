// SPDX-License-Identifier: Apache-2.0
// The simulated scene: an arm-like generalised cylinder wearing the checker suit, seen by a
// calibrated stereo rig, with known ground truth. Pure and deterministic: the same config, time and
// frame index render the same image, whatever the order of calls.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/calibration.hpp"
#include "skincap/core/base/ground_truth.hpp"
#include "skincap/core/base/result.hpp"
#include "skincap/core/io/take.hpp"

namespace skincap::core {

// Every scenario starts at the rest pose at t = 0 (unoccluded, no bulge) and is a smooth function
// of time:
//   rest       static
//   bulge      biceps bulge grows to 14 mm and relaxes (period 4 s, peak at 2 s)
//   occlusion  a fist-like ellipsoid swings across between the rig and the arm and back (period
//              6 s, out of view near 0, 3, 6 s; it hides corners in one view, then both), 7 mm
//              bulge
//   fast       roll about the arm's axis, swing and translation: up to ~12 px/frame at 60 fps
//   flexion    elbow bend to 50 degrees and back (period 4 s) with a 12 mm bulge at full flexion
enum class Scenario { rest, bulge, occlusion, fast, flexion };

const char* scenario_name(Scenario s);
std::optional<Scenario> scenario_from_name(std::string_view name);
std::vector<std::string> scenario_names();

struct SceneConfig {
    Scenario scenario = Scenario::rest;
    uint64_t seed = 1;
    double square_mm = 20.0;          // checker square at rest [mm], 4..50
    cv::Size image_size{1456, 1088};  // [px] (IMX296)
    double noise_sigma = 2.0;         // sensor noise [grey levels, 8-bit]
    double blur_sigma_px = 0.7;       // optical blur [px]
    bool photometric_effects = true;  // false: no noise, no blur (tests of geometric agreement)
};

class SuitScene {
  public:
    static Result<SuitScene> create(const SceneConfig& config);

    const SceneConfig& config() const;
    const StereoCalibration& calibration() const;
    FabricInfo fabric() const;

    // Renders view 0 (left) or 1 (right) at t_ns (since the take's start, mid-exposure) into out
    // (CV_8UC1, reallocated only when its size or type differ). frame_index seeds the noise (with
    // config.seed and the view). Another view index gives a black image. Safe to call from several
    // threads at once (working buffers are per thread).
    void render(int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) const;

    // Every suit corner at t_ns, always the same corners in the same order (u major, then v): u
    // along the arm from the shoulder-side cuff, v around it from the front; corner (u, v) is at
    // fabric coordinate (u, v) in squares. Position in the left-camera frame [mm]; visible in a
    // view = inside the image by 6 px, and the corner and the points a quarter square from it
    // along its four checker lines all face the camera (cos > 0.15) and are hidden neither by the
    // occluder nor by the arm itself (a corner on the arm's outline shows half an X-junction).
    std::vector<GroundTruthCorner> ground_truth(int64_t t_ns) const;

  private:
    struct Model;
    explicit SuitScene(std::shared_ptr<const Model> model);
    std::shared_ptr<const Model> model_;  // immutable, shared by copies (render is const and pure)
};

}  // namespace skincap::core
