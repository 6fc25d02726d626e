// SPDX-License-Identifier: Apache-2.0
// The simulated scene: an arm-like generalised cylinder wearing the checker suit (Dellas & Reveret
// 2004, section 5.1: 2 cm squares at rest), seen by a verging stereo pair with lens distortion.
//
// One parametrisation serves both the ground truth and the image: fabric coordinates (u, v) map to
// the arm's surface parameters (s along the axis, theta around it), which the pose of time t maps
// to 3D. The renderer rasterises a fine triangle mesh whose vertices lie at fabric coordinates
// (i/n, j/n): every checker corner is a mesh vertex and every checker line a chain of mesh edges,
// so a rendered corner sits exactly at the projection of its ground-truth position, distortion
// included (vertices are projected with the full model; vertices are snapped to 1/256 px). Inside a
// triangle (u, v) are interpolated affinely in screen space and the checker is antialiased
// analytically from their gradients. The ground truth's self-occlusion test uses a depth map of the
// same mesh, so what it calls visible is what the image shows.
#include "skincap/core/sim/scene.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <exception>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "raster.hpp"
#include "suit_model.hpp"

namespace skincap::core {

using namespace scene_detail;

// ---- Public interface ----

const char* scenario_name(Scenario s) {
    switch (s) {
        case Scenario::rest:
            return "rest";
        case Scenario::bulge:
            return "bulge";
        case Scenario::occlusion:
            return "occlusion";
        case Scenario::fast:
            return "fast";
        case Scenario::flexion:
            return "flexion";
        case Scenario::stress:
            return "stress";
        case Scenario::seam:
            return "seam";
    }
    return "unknown";
}

std::optional<Scenario> scenario_from_name(std::string_view name) {
    for (Scenario s : {Scenario::rest, Scenario::bulge, Scenario::occlusion, Scenario::fast,
                       Scenario::flexion, Scenario::stress, Scenario::seam}) {
        if (name == scenario_name(s))
            return s;
    }
    return std::nullopt;
}

std::vector<std::string> scenario_names() {
    return {"rest", "bulge", "occlusion", "fast", "flexion", "stress", "seam"};
}

StressParams draw_stress_params(uint64_t seed) {
    // A counter-based stream: draw k is splitmix64 of the seed's hash plus k. New draws go at the
    // end, so that the earlier ones keep their values.
    const uint64_t base = splitmix64(seed ^ 0x57E55C0FFEEull);
    uint64_t k = 0;
    const auto uniform = [&](double lo, double hi) {
        ++k;
        return lo + (hi - lo) * unit_double(splitmix64(base + k * 0x9E3779B97F4A7C15ull));
    };
    StressParams p;
    p.seed = seed;
    p.square_mm = uniform(15.0, 25.0);
    p.image_size = uniform(0.0, 1.0) < 0.5 ? cv::Size(1280, 1024) : cv::Size(1456, 1088);
    p.distance_mm = uniform(700.0, 1300.0);
    p.blur_sigma_px = uniform(0.5, 1.3);
    p.noise_sigma = uniform(1.0, 4.0);
    for (int v = 0; v < 2; ++v) {
        p.k1[v] = uniform(-0.3, 0.1);
        p.k2[v] = std::abs(p.k1[v]) * uniform(-0.15, 0.15);
        p.p1[v] = uniform(-1e-3, 1e-3);
        p.p2[v] = uniform(-1e-3, 1e-3);
    }
    p.lamp_rig_mm =
        cv::Vec3d(uniform(-350.0, 350.0), uniform(-350.0, 150.0), uniform(-50.0, 150.0));
    for (int v = 0; v < 2; ++v) {
        p.ramp_min[v] = uniform(0.6, 0.9);
        p.ramp_angle_rad[v] = uniform(0.0, kTwoPi);
    }
    // Roll: a slow swing (most of the range) and a faster wobble (the reversals). The swing starts
    // near one of its extremes, so that over the first seconds it turns the arm one way by up to
    // twice its amplitude, bringing new columns of the suit into view.
    p.roll_amp_deg = {uniform(30.0, 55.0), uniform(4.0, 15.0)};
    p.roll_period_s = {uniform(2.4, 4.0), uniform(0.4, 0.9)};
    const double extreme = uniform(0.0, 1.0) < 0.5 ? 0.5 * kPi : 1.5 * kPi;
    p.roll_phase_rad = {extreme + uniform(-0.4, 0.4), uniform(0.0, kTwoPi)};
    constexpr double kMaxRollDegPerFrame = 4.0, kFps = 60.0;
    double rate = 0;  // bound of the roll rate [deg/frame]
    for (int i = 0; i < 2; ++i)
        rate += p.roll_amp_deg[i] * kTwoPi / p.roll_period_s[i] / kFps;
    if (rate > kMaxRollDegPerFrame) {
        for (double& a : p.roll_amp_deg)
            a *= kMaxRollDegPerFrame / rate;
        rate = kMaxRollDegPerFrame;
    }
    p.max_roll_deg_per_frame = rate;
    p.flex_deg = uniform(0.0, 50.0);
    p.flex_period_s = uniform(2.0, 5.0);
    p.flex_phase_rad = uniform(0.0, 0.5 * kPi);
    p.shift_amp_mm = cv::Vec3d(uniform(20.0, 70.0), uniform(10.0, 40.0), uniform(10.0, 80.0));
    for (int i = 0; i < 3; ++i) {
        p.shift_period_s[i] = uniform(1.0, 3.0);
        p.shift_phase_rad[i] = uniform(0.0, kTwoPi);
    }
    // Image speed bound: across the view at the arm's distance, plus the change of scale of the
    // arm's ends (200 mm off centre) as it moves in depth.
    const double focal_px = kFocalPx1456 * p.image_size.width / 1456.0;
    const auto speed = [&](int i) { return p.shift_amp_mm[i] * kTwoPi / p.shift_period_s[i]; };
    const double mm_per_s =
        std::hypot(speed(0), speed(1)) + speed(2) * 200.0 / p.distance_mm;  // in the image plane
    const double px_per_frame = mm_per_s * focal_px / p.distance_mm / kFps;
    constexpr double kMaxShiftPxPerFrame = 10.0;
    const double shift_scale =
        px_per_frame > kMaxShiftPxPerFrame ? kMaxShiftPxPerFrame / px_per_frame : 1.0;
    p.shift_amp_mm *= shift_scale;
    p.max_shift_px_per_frame = px_per_frame * shift_scale;
    p.occluder_start_s = uniform(0.25, 1.2);
    p.occluder_duration_s = uniform(0.5, 1.2);
    p.occluder_depth_mm = p.distance_mm * uniform(0.55, 0.75);
    p.occluder_y_mm = uniform(-40.0, 50.0);
    p.occluder_direction = uniform(0.0, 1.0) < 0.5 ? -1 : 1;
    return p;
}

double stress_roll_deg(const StressParams& p, double t_s) {
    double roll = 0;
    for (int i = 0; i < 2; ++i)
        roll +=
            p.roll_amp_deg[i] * (std::sin(kTwoPi * t_s / p.roll_period_s[i] + p.roll_phase_rad[i]) -
                                 std::sin(p.roll_phase_rad[i]));
    return roll;
}

double seam_roll_deg(double t_s) {
    // The rate is rate * smooth01(t / ramp); its integral over the ramp is rate * ramp (x^3 -
    // x^4 / 2), x = t / ramp: half the ramp's time at full rate.
    const double rate_deg_s = kSeamRollDegPerFrame * kSeamFps;
    const double ramp_s = kSeamRampFrames / kSeamFps;
    if (t_s <= 0.0)
        return 0.0;
    if (t_s < ramp_s) {
        const double x = t_s / ramp_s;
        return rate_deg_s * ramp_s * x * x * x * (1.0 - 0.5 * x);
    }
    return rate_deg_s * (t_s - 0.5 * ramp_s);
}

struct SuitScene::Model : SceneData {};

SuitScene::SuitScene(std::shared_ptr<const Model> model) : model_(std::move(model)) {}

Result<SuitScene> SuitScene::create(const SceneConfig& config) {
    constexpr int kMinSide = 64, kMaxSide = 8192;
    const cv::Size& size = config.image_size;
    if (size.width < kMinSide || size.width > kMaxSide || size.height < kMinSide ||
        size.height > kMaxSide) {
        return make_error(Errc::invalid_argument,
                          "SceneConfig.image_size must be between " + std::to_string(kMinSide) +
                              " and " + std::to_string(kMaxSide) + " px on each side, got " +
                              std::to_string(size.width) + "x" + std::to_string(size.height));
    }
    constexpr double kMinSquareMm = 4.0, kMaxSquareMm = 50.0;  // >= 2 corner rows on the arm
    if (!(config.square_mm >= kMinSquareMm && config.square_mm <= kMaxSquareMm)) {
        return make_error(
            Errc::invalid_argument,
            "SceneConfig.square_mm must be in [4, 50] mm, got " + std::to_string(config.square_mm));
    }
    if (!(config.noise_sigma >= 0.0 && std::isfinite(config.noise_sigma))) {
        return make_error(Errc::invalid_argument,
                          "SceneConfig.noise_sigma must be finite and >= 0, got " +
                              std::to_string(config.noise_sigma));
    }
    if (!(config.blur_sigma_px >= 0.0 && config.blur_sigma_px <= 20.0)) {
        return make_error(Errc::invalid_argument,
                          "SceneConfig.blur_sigma_px must be in [0, 20] px, got " +
                              std::to_string(config.blur_sigma_px));
    }
    if (std::string_view(scenario_name(config.scenario)) == "unknown") {
        return make_error(Errc::invalid_argument,
                          "SceneConfig.scenario is not a known scenario (" +
                              std::to_string(static_cast<int>(config.scenario)) + ")");
    }
    try {
        auto m = std::make_shared<Model>();
        m->config = config;
        if (config.scenario == Scenario::stress) {
            // Everything drawn from the seed; the drawn values replace the config's.
            m->stress = draw_stress_params(config.seed);
            m->config.square_mm = m->stress.square_mm;
            m->config.image_size = m->stress.image_size;
            m->config.noise_sigma = m->stress.noise_sigma;
            m->config.blur_sigma_px = m->stress.blur_sigma_px;
        }
        build_rig(*m);
        const double sq = m->config.square_mm;
        m->cells = std::clamp(static_cast<int>(std::ceil(sq / 2.5)), 4, 16);  // cells ~2.5 mm
        m->n_u = static_cast<int>(std::floor((kArmLengthMm - 2.0 * kSuitMinSkinMm) / sq));
        m->s0 = 0.5 * (kArmLengthMm - m->n_u * sq);
        double r_min = std::numeric_limits<double>::infinity();
        for (double s = m->s0; s <= m->s0 + m->n_u * sq; s += 1.0)
            r_min = std::min(r_min, rest_radius_mm(s));
        if (config.scenario == Scenario::seam) {
            // A closed sleeve: as many squares around as fit the mean rest radius, even so that
            // the checker alternates across the seam too (an odd count would put two squares of
            // one colour side by side there: no X-corners along it).
            double r_sum = 0;
            int r_n = 0;
            for (double s = m->s0; s <= m->s0 + m->n_u * sq; s += 1.0)
                r_sum += rest_radius_mm(s), ++r_n;
            const double r_ref_mm = r_sum / r_n;
            m->v_half = std::max(2, static_cast<int>(std::lround(kPi * r_ref_mm / sq)));
            m->around = 2 * m->v_half;
        } else {
            m->v_half = static_cast<int>(std::floor((kPi - kSuitBackGapRad) * r_min / sq));
        }
        build_arm_mesh(*m);
        build_occluder_mesh(*m);
        for (int v = 0; v < 2; ++v)
            m->background[v] = render_background(*m, m->cam[v], config.seed);
        return SuitScene(std::move(m));
    } catch (const std::exception& e) {
        return make_error(Errc::internal, std::string("SuitScene::create: ") + e.what());
    }
}

const SceneConfig& SuitScene::config() const {
    return model_->config;
}

const StereoCalibration& SuitScene::calibration() const {
    return model_->calib;
}

std::optional<StressParams> SuitScene::stress_params() const {
    if (model_->config.scenario != Scenario::stress)
        return std::nullopt;
    return model_->stress;
}

FabricInfo SuitScene::fabric() const {
    FabricInfo f;
    f.square_mm = model_->config.square_mm;
    f.around_squares = model_->around;
    return f;
}

void SuitScene::render(int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) const {
    try {
        out.create(model_->config.image_size, CV_8UC1);
        if (view != 0 && view != 1) {
            out.setTo(0);  // no such camera
            return;
        }
        render_view(*model_, view, t_ns, frame_index, out);
    } catch (const std::exception&) {
        // Only allocation failure gets here; the contract has no error channel: a black frame.
        if (!out.empty())
            out.setTo(0);
    }
}

std::vector<GroundTruthCorner> SuitScene::ground_truth(int64_t t_ns) const {
    const Model& m = *model_;
    const Pose p = m.pose_at(t_ns);
    std::vector<GroundTruthCorner> out;
    try {
        // Self-occlusion: a depth map of the arm alone per view, from the same mesh as the image.
        Scratch& k = scratch();
        std::vector<Vec3>& pos = k.gt_pos;
        m.arm_positions(p, pos);
        cv::Mat1f* depth = k.gt_depth;
        for (int view = 0; view < 2; ++view) {
            const Camera& cam = m.cam[view];
            std::vector<ScreenVertex>& sv = k.gt_sv;
            project_vertices(cam, pos, nullptr, m.light_left, sv);
            cv::Mat1f& d = depth[view];
            reset_buffer(d, cv::Size(cam.width, cam.height), k.gt_dirty[view],
                         std::numeric_limits<float>::infinity());
            for (const Tri& t : m.arm_tris) {
                if (!sv[t[0]].ok || !sv[t[1]].ok || !sv[t[2]].ok ||
                    !front_facing(pos, t, cam.centre))
                    continue;
                const ScreenVertex* const v3[3] = {&sv[t[0]], &sv[t[1]], &sv[t[2]]};
                TriSetup setup;
                if (!setup_triangle(v3, setup))
                    continue;
                const double zs[3] = {v3[setup.order[0]]->z, v3[setup.order[1]]->z,
                                      v3[setup.order[2]]->z};
                double zx, zy;
                plane_gradient(setup, zs, zx, zy);
                k.gt_dirty[view] |= triangle_box(setup, cam.width, cam.height);
                scan_triangle(setup, cam.width, cam.height, [&](int px, int py) {
                    const float z =
                        static_cast<float>(zs[0] + zx * (px - setup.X[0]) + zy * (py - setup.Y[0]));
                    float& cell = d(py, px);
                    cell = std::min(cell, z);
                });
            }
        }

        constexpr double kH = 1e-3;  // [squares] finite-difference step for the normal
        const double kSeenFacingCos = std::cos(kSeenMaxAngleDeg * kDegToRad);
        // [px] around a corner that must be seen: the X-corner detector's outer ring (7/5 of its
        // radius of 5 px) and one more for its bilinear samples.
        constexpr double kSeenPx = 8.0;
        // A fabric point at (fu, fv) is seen in a view: in the image (corners: by the margin),
        // facing the camera, hidden neither by the occluder nor by the arm itself.
        auto surface_point_visible = [&](int view, double fu, double fv, bool with_margin,
                                         double min_facing = kFacingCos,
                                         double* angle_deg = nullptr) {
            const Vec3 x = m.fabric_point(fu, fv, p);
            const Vec3 du = m.fabric_point(fu + kH, fv, p) - m.fabric_point(fu - kH, fv, p);
            const Vec3 dv = m.fabric_point(fu, fv + kH, p) - m.fabric_point(fu, fv - kH, p);
            const Vec3 normal = dv.cross(du).normalized();  // outward
            const Camera& cam = m.cam[view];
            const double margin = with_margin ? kImageMarginPx : 0.0;
            double px = 0, py = 0, z = 0;
            if (!cam.project(x, px, py, z) || px < margin || py < margin ||
                px > cam.width - 1 - margin || py > cam.height - 1 - margin)
                return false;
            const Vec3 to_cam = cam.centre - x;
            const double facing = normal.dot(to_cam) / to_cam.norm();
            if (angle_deg)
                *angle_deg = std::acos(std::clamp(facing, -1.0, 1.0)) / kDegToRad;
            if (facing <= min_facing || (p.occluder && occluder_hides(p, cam.centre, x)))
                return false;
            // Hidden by the arm itself if its depth map is clearly nearer than the point. The map
            // holds the surface at the pixel centre, up to 0.7 px away: allow for the depth slope
            // of a surface seen at this angle.
            const int ix = static_cast<int>(std::lround(px));
            const int iy = static_cast<int>(std::lround(py));
            const double tan_angle = std::sqrt(1.0 - facing * facing) / facing;
            const double tol_mm = 1.0 + (z / cam.fx) * tan_angle;
            return depth[view](iy, ix) >= z - tol_mm;
        };
        // Open: the suit's edge columns (+-v_half) have no squares beyond them, no corners. Closed:
        // column -v_half is the seam, a corner like any other.
        const int v_lo = m.around > 0 ? -m.v_half : -(m.v_half - 1);
        out.reserve(static_cast<size_t>(m.n_u - 1) * (m.v_half - 1 - v_lo + 1));
        for (int u = 1; u < m.n_u; ++u) {
            for (int v = v_lo; v <= m.v_half - 1; ++v) {
                GroundTruthCorner c;
                c.u = u;
                c.v = v;
                const Vec3 x = m.fabric_point(u, v, p);
                c.pos_mm = cv::Point3d(x.x(), x.y(), x.z());
                // Seen: the corner and the four squares that meet at it, as far along each checker
                // line as a ring detector looks (kSeenPx in the image). A corner on the arm's
                // outline, its far squares folded out of sight, is no X-junction in the image.
                const double dir[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
                for (int view = 0; view < 2; ++view) {
                    const Camera& cam = m.cam[view];
                    // The geometry's own visibility and viewing angle (the scorer's coverage).
                    c.seen[view] =
                        surface_point_visible(view, u, v, true, kSeenFacingCos, &c.angle_deg[view]);
                    if (!std::isfinite(c.angle_deg[view])) {
                        // Outside the image or behind the camera: the angle still, for the record.
                        const Vec3 du = m.fabric_point(u + kH, v, p) - m.fabric_point(u - kH, v, p);
                        const Vec3 dv = m.fabric_point(u, v + kH, p) - m.fabric_point(u, v - kH, p);
                        const Vec3 to_cam = cam.centre - x;
                        const double facing = dv.cross(du).normalized().dot(to_cam) / to_cam.norm();
                        c.angle_deg[view] = std::acos(std::clamp(facing, -1.0, 1.0)) / kDegToRad;
                    }
                    bool vis = surface_point_visible(view, u, v, true);
                    double cx = 0, cy = 0, cz = 0;
                    vis = vis && cam.project(x, cx, cy, cz);
                    for (int a = 0; a < 4 && vis; ++a) {
                        // Along the line to where it is kSeenPx from the corner in the image
                        // (foreshortening grows towards the outline: marched, not extrapolated);
                        // more than most of a square is no X-junction either.
                        // Start where a short step's image length extrapolates to kSeenPx (the
                        // image length grows slower than that towards the outline, never faster).
                        const Vec3 y0 =
                            m.fabric_point(u + 0.01 * dir[a][0], v + 0.01 * dir[a][1], p);
                        double x0 = 0, yy0 = 0, z0 = 0;
                        if (!cam.project(y0, x0, yy0, z0)) {
                            vis = false;
                            break;
                        }
                        const double px_per_square = std::hypot(x0 - cx, yy0 - cy) / 0.01;
                        double q = px_per_square > 0 ? kSeenPx / px_per_square - 0.05 : 0.8;
                        bool far_enough = false;
                        while (!far_enough && q < 0.8) {
                            q += 0.05;
                            const Vec3 y = m.fabric_point(u + q * dir[a][0], v + q * dir[a][1], p);
                            double yx = 0, yy = 0, yz = 0;
                            if (!cam.project(y, yx, yy, yz))
                                break;
                            far_enough = std::hypot(yx - cx, yy - cy) >= kSeenPx;
                        }
                        vis = far_enough &&
                              surface_point_visible(view, u + q * dir[a][0], v + q * dir[a][1],
                                                    false) &&
                              surface_point_visible(view, u + 0.5 * q * dir[a][0],
                                                    v + 0.5 * q * dir[a][1], false);
                    }
                    (view == 0 ? c.vis_left : c.vis_right) = vis;
                }
                out.push_back(c);
            }
        }
    } catch (const std::exception&) {
        out.clear();  // only allocation failure gets here
    }
    return out;
}

}  // namespace skincap::core
