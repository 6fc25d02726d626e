// SPDX-License-Identifier: Apache-2.0
// The simulated scene: an arm-like generalised cylinder wearing the checker suit, seen by a
// calibrated stereo rig, with known ground truth. Pure and deterministic: the same config, time and
// frame index render the same image, whatever the order of calls.
#pragma once

#include <array>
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

// Every scenario but stress starts at the rest pose at t = 0 (unoccluded, no bulge) and is a
// smooth function of time:
//   rest       static
//   bulge      biceps bulge grows to 14 mm and relaxes (period 4 s, peak at 2 s)
//   occlusion  a fist-like ellipsoid swings across between the rig and the arm and back (period
//              6 s, out of view near 0, 3, 6 s; it hides corners in one view, then both), 7 mm
//              bulge
//   fast       roll about the arm's axis, swing and translation: up to ~12 px/frame at 60 fps
//   flexion    elbow bend to 50 degrees and back (period 4 s) with a 12 mm bulge at full flexion
//   stress     randomised: every parameter drawn from the seed (draw_stress_params): square size,
//              lens distortion (in the calibration too), resolution, arm distance, lamp position
//              with 1/r^2 falloff and a brightness ramp across the image, blur, noise, and the
//              motion (roll about the arm's axis up to 4 degrees a frame with reversals, elbow
//              flexion, translation up to 10 px a frame, one occluder pass). The config's
//              square_mm, image_size, noise_sigma and blur_sigma_px are overridden by the draw
//              (config() returns the drawn values). Frame 0 shows the front of the suit,
//              unoccluded, but not necessarily at the rest pose.
//   seam       a closed sleeve: the suit has no strip of bare skin at the back, its grid closes on
//              itself around the arm with N = fabric().around_squares squares (the even number
//              nearest 2 pi r / square_mm, r the mean rest radius over the suit; squares stretched
//              where the arm is thicker, compressed where thinner), its seam at the back; the
//              arm turns steadily about its own axis (seam_roll_deg: 2.75 degrees a frame at 60
//              fps after a 10-frame ease-in, 316 degrees by frame 120) so that the seam passes
//              through both views and columns that left on one side come back on the other.
enum class Scenario { rest, bulge, occlusion, fast, flexion, stress, seam };

const char* scenario_name(Scenario s);
std::optional<Scenario> scenario_from_name(std::string_view name);
std::vector<std::string> scenario_names();

// The stress scenario's parameters, all drawn from the seed with splitmix64 (the same on every
// standard library). Times in seconds of scene time; rates "per frame" are at 60 fps.
struct StressParams {
    uint64_t seed = 0;
    double square_mm = 20.0;          // 15..25
    cv::Size image_size{1456, 1088};  // 1280x1024 or 1456x1088 (focal length scaled with width)
    double distance_mm = 1000.0;      // rig origin to the arm's axis, 700..1300
    double blur_sigma_px = 0.7;       // 0.5..1.3
    double noise_sigma = 2.0;         // 1..4 grey levels
    // Lens distortion per view (OpenCV's k1, k2, p1, p2; k3 = 0), in the calibration too.
    std::array<double, 2> k1{}, k2{}, p1{}, p2{};  // k1 -0.3..0.1, |k2| <= 0.15 |k1|, |p| <= 1e-3
    // Light: the lamp in the rig frame [mm] (x right, y down, z forward; the cameras at
    // (+-75, 0, 0)), its light falling off as 1 / r^2 (1 at the arm's rest centre); and per view a
    // multiplicative brightness ramp across the image: ramp_min at one edge, 1 at the opposite
    // one, along the image direction ramp_angle_rad.
    cv::Vec3d lamp_rig_mm{0, -60, 0};
    std::array<double, 2> ramp_min{}, ramp_angle_rad{};  // 0.6..0.9, 0..2 pi
    // Roll about the arm's own axis: sum over i of amp_i (sin(2 pi t / period_i + phase_i) -
    // sin(phase_i)), 0 at t = 0; amplitudes scaled down so that the rate stays <= 4 deg/frame.
    // The slow swing (i = 0, 30..55 deg, 2.4..4 s) starts near an extreme (phase pi/2 or 3 pi/2
    // +- 0.4), the wobble (i = 1, 4..15 deg, 0.4..0.9 s) anywhere.
    std::array<double, 2> roll_amp_deg{}, roll_period_s{}, roll_phase_rad{};
    // Elbow flexion flex_deg * (1 - cos(2 pi t / flex_period_s + flex_phase_rad)) / 2, with a
    // biceps bulge of 12 mm * flex_deg / 50 at full flexion.
    double flex_deg = 0, flex_period_s = 4, flex_phase_rad = 0;  // 0..50, 2..5 s, 0..pi/2
    // Translation of the arm in the rig frame, per axis amp (sin(2 pi t / period + phase) -
    // sin(phase)); amplitudes scaled down so that the image moves <= 10 px/frame.
    cv::Vec3d shift_amp_mm, shift_period_s, shift_phase_rad;
    // One pass of the occluder between the rig and the arm, from one side of the view to the
    // other, during [start, start + duration]; absent at other times.
    double occluder_start_s = 0, occluder_duration_s = 1;  // 0.25..1.2 s, 0.5..1.2 s
    double occluder_depth_mm = 600;                        // 0.55..0.75 of distance_mm
    double occluder_y_mm = 0;                              // -40..50 (rig y, down)
    int occluder_direction = 1;                            // +1: left to right in the image
    // Derived bounds (at 60 fps): of the roll rate, and of the translation's image speed.
    double max_roll_deg_per_frame = 0;
    double max_shift_px_per_frame = 0;
};

StressParams draw_stress_params(uint64_t seed);
// The stress scenario's roll about the arm's axis at t_s [degrees] (0 at t = 0).
double stress_roll_deg(const StressParams& p, double t_s);
// The seam scenario's turn about the arm's axis at t_s [degrees]: 0 at t = 0, the rate eased in
// (smoothstep) to 2.75 degrees a frame (at 60 fps) over 10 frames, then steady, one way.
double seam_roll_deg(double t_s);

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
    // The stress scenario's drawn parameters (draw_stress_params(config.seed)); nullopt for the
    // other scenarios.
    std::optional<StressParams> stress_params() const;

    // Renders view 0 (left) or 1 (right) at t_ns (since the take's start, mid-exposure) into out
    // (CV_8UC1, reallocated only when its size or type differ). frame_index seeds the noise (with
    // config.seed and the view). Another view index gives a black image. Safe to call from several
    // threads at once (working buffers are per thread).
    void render(int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) const;

    // Every suit corner at t_ns, always the same corners in the same order (u major, then v): u
    // along the arm from the shoulder-side cuff, v around it from the front; corner (u, v) is at
    // fabric coordinate (u, v) in squares. Open suit: v in (-v_half, v_half), the edge columns
    // excluded; closed (the seam scenario, N = fabric().around_squares): every corner once, v in
    // [-N/2, N/2), corner -N/2 on the seam at the back (v and v + N are the same corner). Position
    // in the left-camera frame [mm]; visible in a view = inside the image by 6 px, and the corner
    // and the points a quarter square from it along its four checker lines all face the camera (cos
    // > 0.15) and are hidden neither by the occluder nor by the arm itself (a corner on the arm's
    // outline shows half an X-junction).
    std::vector<GroundTruthCorner> ground_truth(int64_t t_ns) const;

  private:
    struct Model;
    explicit SuitScene(std::shared_ptr<const Model> model);
    std::shared_ptr<const Model> model_;  // immutable, shared by copies (render is const and pure)
};

}  // namespace skincap::core
