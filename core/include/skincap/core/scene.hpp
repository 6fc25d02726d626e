// The simulated scene: an arm-like generalised cylinder wearing the checker suit, seen by a
// calibrated stereo rig, with known ground truth. Pure and deterministic: the same config, time and
// frame index render the same image, whatever the order of calls.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/calibration.hpp"
#include "skincap/core/ground_truth.hpp"
#include "skincap/core/result.hpp"
#include "skincap/core/take.hpp"

namespace skincap::core {

enum class Scenario { rest, bulge, occlusion, fast, flexion };

const char* scenario_name(Scenario s);
std::optional<Scenario> scenario_from_name(std::string_view name);
std::vector<std::string> scenario_names();

struct SceneConfig {
    Scenario scenario = Scenario::rest;
    uint64_t seed = 1;
    double square_mm = 20.0;          // checker square at rest [mm]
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
    // (CV_8UC1, reallocated only when its size or type differ). frame_index seeds the noise.
    void render(int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) const;

    // Every suit corner at t_ns: position in the left-camera frame [mm] and visibility per view.
    std::vector<GroundTruthCorner> ground_truth(int64_t t_ns) const;

  private:
    struct Model;
    explicit SuitScene(std::shared_ptr<const Model> model);
    std::shared_ptr<const Model> model_;  // immutable, shared by copies (render is const and pure)
};

}  // namespace skincap::core
