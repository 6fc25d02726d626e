// SPDX-License-Identifier: Apache-2.0
// The simulated world's suit model (scene.cpp's private parts): an arm-like generalised cylinder
// wearing the checker suit, the occluder, the rig's cameras, and the poses of each scenario over
// time. suit_model.cpp builds the meshes and backgrounds; raster.cpp draws them; scene.cpp is the
// public SuitScene with its ground truth.
#pragma once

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

#include "skincap/core/sim/scene.hpp"

namespace skincap::core::scene_detail {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kTwoPi = 2.0 * kPi;
constexpr double kDegToRad = kPi / 180.0;

// ---- The arm, in its local frame: e1 along the axis (s), e2 towards the cameras at rest, e3 = e1
// x e2 (down in the image). A surface point is c(s) + r (cos theta e2 + sin theta e3), bent at the
// elbow and moved rigidly. ----
constexpr double kArmLengthMm = 320.0;    // the cylinder proper, s in [0, L]
constexpr double kCapMm = 35.0;           // rounded ends beyond [0, L] (shoulder and wrist side)
constexpr double kSuitMinSkinMm = 10.0;   // bare skin at least this long between cuff and cap
constexpr double kSuitBackGapRad = 0.35;  // the suit leaves a strip of skin at the back (its seam)
// The seam scenario's steady turn about the arm's own axis, eased in over the first frames (at 60
// fps): 2.75 deg/frame turns it by more than 300 degrees in 120 frames despite the ramp.
constexpr double kSeamRollDegPerFrame = 2.75;
constexpr double kSeamRampFrames = 10.0;
constexpr double kSeamFps = 60.0;
constexpr double kMidMm = kArmLengthMm / 2;  // local origin on the axis

// Radius at rest: upper arm (biceps) thicker, elbow narrower, forearm muscle, thin wrist: 40-52 mm.
inline double rest_radius_mm(double s) {
    s = std::clamp(s, 0.0, kArmLengthMm);
    const double a = (s - 70.0) / 100.0, b = (s - 240.0) / 45.0;
    return 40.0 + 12.0 * std::exp(-a * a) + 4.0 * std::exp(-b * b);
}

// The biceps bulge: a smooth bump on the upper arm, facing the cameras (theta < 0 is up).
constexpr double kBulgeSMm = 95.0, kBulgeSigmaSMm = 40.0;
constexpr double kBulgeTheta = -0.2, kBulgeSigmaTheta = 0.8;

// The elbow: a circular-arc bend of the axis over [kElbowS, kElbowS + kElbowLen] (curvature times
// radius stays below 0.5 at the largest bend, so the inner side never folds).
constexpr double kElbowSMm = 175.0, kElbowLenMm = 95.0;

// The occluder: a fist-like ellipsoid passing between the rig and the arm.
constexpr double kOccluderAlbedo = 0.45;
const Vec3 kOccluderSemiAxesMm{48.0, 40.0, 44.0};

// Albedos of the suit and the bare skin (caps, cuffs, the suit's back gap).
constexpr double kWhiteAlbedo = 0.85, kBlackAlbedo = 0.08, kSkinAlbedo = 0.55;
constexpr double kAmbient = 0.1;  // share of the light that does not depend on the surface normal

// Ground truth: a corner is visible only this far inside the image and only if it faces the camera
// by more than the grazing threshold (normal . direction to the camera).
constexpr double kImageMarginPx = 6.0;
constexpr double kFacingCos = 0.15;

// The rig (a frame of its own; everything is stored in the left-camera frame): cameras on the
// x axis, verging on the arm, lit by one lamp between them.
constexpr double kBaselineMm = 150.0;
constexpr double kArmDistanceMm = 1000.0;  // rig origin to the arm's axis
constexpr double kWallDistanceMm = 2300.0;
constexpr double kFocalPx1456 = 2900.0;  // 10 mm lens, 3.45 um pixels, at 1456 px width
constexpr double kSensorWidthPx = 1456.0;

constexpr double kNearMm = 50.0;
constexpr int kSubpixelBits = 8;  // vertex snapping: 1/256 px, exact edge functions in int64
constexpr double kSubpixel = 1 << kSubpixelBits;

// ---- Small helpers ----

inline uint64_t splitmix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

inline double unit_double(uint64_t x) {
    return static_cast<double>(x >> 11) * (1.0 / 9007199254740992.0);
}

inline double smooth01(double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
}

inline Mat3 rot_x(double a) {
    return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix();
}
inline Mat3 rot_y(double a) {
    return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix();
}
inline Mat3 rot_z(double a) {
    return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix();
}

// 0 at t = 0, 1 at half the period: the shape of every "grow and relax" motion.
inline double rise(double t_s, double period_s) {
    return 0.5 * (1.0 - std::cos(kTwoPi * t_s / period_s));
}
inline double wave(double t_s, double period_s) {
    return std::sin(kTwoPi * t_s / period_s);
}

// ---- Camera ----

struct Camera {
    Mat3 R;  // x_view = R x_left + t
    Vec3 t;
    Vec3 centre;  // in the left frame
    double fx, fy, cx, cy;
    double k1, k2, p1, p2, k3;
    double r2_max;  // beyond this (normalised radius^2) the polynomial may fold back: not projected
    int width, height;

    // OpenCV's model (cv::projectPoints with 5 coefficients). False behind the camera or outside
    // the domain where the distortion is monotonic.
    bool project(const Vec3& x_left, double& px, double& py, double& z) const {
        const Vec3 xc = R * x_left + t;
        z = xc.z();
        if (!(z > kNearMm))
            return false;
        const double x = xc.x() / z, y = xc.y() / z;
        const double r2 = x * x + y * y;
        if (!(r2 < r2_max))
            return false;
        const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        const double xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        const double yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        px = fx * xd + cx;
        py = fy * yd + cy;
        return true;
    }
};

// ---- Mesh ----

enum Material : uint8_t { kSuit = 0, kSkin = 1, kOccluder = 2 };

struct ArmVertex {
    double s, theta, r_base, cap;  // surface parameters; cap: 1 on the cylinder, -> 0 at the poles
    float u, v;                    // fabric coordinates (meaningful on the suit)
};

using Tri = std::array<int, 3>;

struct Pose {
    double bulge_mm = 0;  // peak radial displacement of the biceps bump
    double kappa = 0;     // elbow curvature [1/mm] (0: straight)
    Mat3 A = Mat3::Identity();
    Vec3 o = Vec3::Zero();  // x_left = A x_local + o
    bool occluder = false;
    Mat3 occ_R = Mat3::Identity();  // occluder axes in the left frame
    Vec3 occ_c = Vec3::Zero();      // occluder centre in the left frame
};

// The immutable scene: rig, calibration, meshes, backgrounds. (SuitScene::Model is private; the
// free functions below work on this base.)
struct SceneData {
    SceneConfig config;
    StereoCalibration calib;
    Camera cam[2];
    Vec3 light_left;   // the lamp, between the cameras
    Mat3 rig_to_left;  // x_left = rig_to_left (x_rig - left_centre_rig)
    Vec3 left_centre_rig;
    Mat3 rest_R_rig;  // arm local -> rig at rest
    Vec3 rest_O_rig;
    cv::Mat1f background[2];  // grey levels: the wall as each camera sees it

    // The stress scenario (config.scenario == stress): its drawn parameters, the lamp's distance
    // to the arm's rest centre (its 1 / r^2 falloff is 1 there; 0: no falloff, the other
    // scenarios) and each view's multiplicative brightness ramp (empty: none).
    StressParams stress;
    double light_ref_mm = 0;
    cv::Mat1f ramp[2];

    // Suit layout: squares u in [0, n_u), v in [-v_half, v_half); `cells` mesh cells per square.
    // A closed suit (the seam scenario; around > 0) has around = 2 v_half squares around the arm,
    // theta = v 2 pi / around, its seam at the back (v = +-v_half); open (around = 0): v by arc
    // length at the rest radius.
    int cells = 8;
    int n_u = 0, v_half = 0;
    int around = 0;
    double s0 = 0;  // s of the suit's cuff at u = 0

    std::vector<ArmVertex> arm_vertices;
    std::vector<Tri> arm_tris;
    std::vector<uint8_t> arm_material;
    // A closed suit's mesh doubles its seam column (v = -v_half and v = +v_half at the same place,
    // for the renderer's affine (u, v)): pairs of such twins, which share one vertex normal.
    std::vector<std::pair<int, int>> arm_twins;
    std::vector<Vec3> occ_unit;  // occluder vertices on the unit sphere
    std::vector<Tri> occ_tris;

    Pose pose_at(int64_t t_ns) const;
    Vec3 surface(double s, double theta, double r_base, double cap, const Pose& p) const;
    Vec3 fabric_point(double u, double v, const Pose& p) const;
    double fabric_theta(double v, double r_rest_mm) const;  // angle around the axis of column v
    void arm_positions(const Pose& p, std::vector<Vec3>& pos) const;
    void occluder_positions(const Pose& p, std::vector<Vec3>& pos) const;
};

using Model = SceneData;

// Building the model (SuitScene::create): the arm and occluder meshes, the rig and its cameras,
// and the wall each camera sees behind the arm.
void build_arm_mesh(Model& m);
void build_occluder_mesh(Model& m);
void build_rig(Model& m);
cv::Mat render_background(const Model& m, const Camera& cam, uint64_t seed);

// True if the segment from `from` to `to` passes through the occluder (ellipsoid).
bool occluder_hides(const Pose& p, const Vec3& from, const Vec3& to);

}  // namespace skincap::core::scene_detail
