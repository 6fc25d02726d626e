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
#include "skincap/core/scene.hpp"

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

namespace skincap::core {

namespace {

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
constexpr double kMidMm = kArmLengthMm / 2;  // local origin on the axis

// Radius at rest: upper arm (biceps) thicker, elbow narrower, forearm muscle, thin wrist: 40-52 mm.
double rest_radius_mm(double s) {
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

constexpr double kNearMm = 50.0;
constexpr int kSubpixelBits = 8;  // vertex snapping: 1/256 px, exact edge functions in int64
constexpr double kSubpixel = 1 << kSubpixelBits;

// ---- Small helpers ----

uint64_t splitmix64(uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

double unit_double(uint64_t x) {
    return static_cast<double>(x >> 11) * (1.0 / 9007199254740992.0);
}

double smooth01(double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
}

Mat3 rot_x(double a) {
    return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix();
}
Mat3 rot_y(double a) {
    return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix();
}
Mat3 rot_z(double a) {
    return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix();
}

// 0 at t = 0, 1 at half the period: the shape of every "grow and relax" motion.
double rise(double t_s, double period_s) {
    return 0.5 * (1.0 - std::cos(kTwoPi * t_s / period_s));
}
double wave(double t_s, double period_s) {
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

Mat3 look_at(const Vec3& from, const Vec3& target) {
    const Vec3 z = (target - from).normalized();
    const Vec3 x = Vec3::UnitY().cross(z).normalized();  // rig y is down, as the cameras' y
    const Vec3 y = z.cross(x);
    Mat3 r;
    r.row(0) = x.transpose();
    r.row(1) = y.transpose();
    r.row(2) = z.transpose();
    return r;
}

// Largest normalised radius^2 up to which r (1 + k1 r^2 + k2 r^4 + k3 r^6) still grows, capped at
// twice the radius of the image corners: the range where projection is one-to-one.
double monotonic_r2(double k1, double k2, double k3, double r_corner) {
    const double r_cap = 2.0 * r_corner;
    constexpr int kSteps = 2000;
    for (int i = 1; i <= kSteps; ++i) {
        const double r = r_cap * i / kSteps, r2 = r * r;
        const double d = 1.0 + r2 * (3.0 * k1 + r2 * (5.0 * k2 + r2 * 7.0 * k3));
        if (d <= 0.05)
            return 0.9 * r2;
    }
    return r_cap * r_cap;
}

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

struct ScreenVertex {
    int64_t x, y;  // 1/256 px
    float z;
    float shade;
    bool ok;
};

// Per rasterised triangle: attribute planes f(x, y) = f0 + fx (x - x0) + fy (y - y0) [px].
struct RasterTri {
    double x0, y0;
    double u0, ux, uy, v0, vx, vy;
    double inv_gu, inv_gv, rho;  // 1 / |grad u|, 1 / |grad v|, cosine between the gradients
    float l0, lx, ly;
    uint8_t material;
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

    // Suit layout: squares u in [0, n_u), v in [-v_half, v_half); `cells` mesh cells per square.
    int cells = 8;
    int n_u = 0, v_half = 0;
    double s0 = 0;  // s of the suit's cuff at u = 0

    std::vector<ArmVertex> arm_vertices;
    std::vector<Tri> arm_tris;
    std::vector<uint8_t> arm_material;
    std::vector<Vec3> occ_unit;  // occluder vertices on the unit sphere
    std::vector<Tri> occ_tris;

    Pose pose_at(int64_t t_ns) const;
    Vec3 surface(double s, double theta, double r_base, double cap, const Pose& p) const;
    Vec3 fabric_point(double u, double v, const Pose& p) const;
    void arm_positions(const Pose& p, std::vector<Vec3>& pos) const;
    void occluder_positions(const Pose& p, std::vector<Vec3>& pos) const;
};

using Model = SceneData;

// The bend plane of the elbow: mostly up in the image, a little towards the cameras.
const Vec3 kBendDir = Vec3(0.0, std::sin(20.0 * kDegToRad), -std::cos(20.0 * kDegToRad));

// ---- Scenarios: smooth functions of time, all at the rest pose at t = 0 ----

Pose SceneData::pose_at(int64_t t_ns) const {
    const double t = static_cast<double>(t_ns) * 1e-9;
    Pose p;
    Mat3 motion = Mat3::Identity();  // about the pivot, in the arm's local frame
    Vec3 shift_rig = Vec3::Zero();
    const Vec3 pivot(0.0 - kMidMm, 0.0, 0.0);  // the shoulder end of the axis
    Vec3 occ_c_rig = Vec3::Zero();
    Mat3 occ_R_rig = Mat3::Identity();
    switch (config.scenario) {
        case Scenario::rest:
            break;
        case Scenario::bulge:
            p.bulge_mm = 14.0 * rise(t, 4.0);  // peak at t = 2 s
            break;
        case Scenario::occlusion:
            p.bulge_mm = 7.0 * rise(t, 3.0);
            // The fist swings across in front of the arm and back (period 6 s): out of both views
            // near t = 0, 3, 6 s; at 700 mm it hides a patch of the arm in one view before the
            // other (the patches are offset by about 50 mm on the arm).
            p.occluder = true;
            occ_c_rig =
                Vec3(-420.0 * std::cos(kTwoPi * t / 6.0), -15.0 + 12.0 * wave(t, 3.0), 700.0);
            occ_R_rig = rot_z(0.4) * rot_y(0.3 * wave(t, 6.0));
            break;
        case Scenario::fast:
            // Roll about the axis, a swing in the image plane about the shoulder, translation: up
            // to about 15 px/frame at 60 fps where the motions add up.
            motion = rot_y(0.12 * wave(t, 1.7)) * rot_x(0.35 * wave(t, 1.6));
            shift_rig = Vec3(45.0 * wave(t, 1.9), 22.0 * wave(t, 1.3), 30.0 * wave(t, 2.3));
            break;
        case Scenario::flexion: {
            const double f = rise(t, 4.0);  // full flexion at t = 2 s
            p.kappa = 50.0 * kDegToRad * f / kElbowLenMm;
            p.bulge_mm = 12.0 * f;  // the biceps bulges as the elbow flexes
            motion = rot_x(0.08 * wave(t, 4.0));
            break;
        }
    }
    const Mat3 A_rig = rest_R_rig * motion;
    const Vec3 o_rig = rest_O_rig + shift_rig + rest_R_rig * (pivot - motion * pivot);
    p.A = rig_to_left * A_rig;
    p.o = rig_to_left * (o_rig - left_centre_rig);
    p.occ_R = rig_to_left * occ_R_rig;
    p.occ_c = rig_to_left * (occ_c_rig - left_centre_rig);
    return p;
}

Vec3 SceneData::surface(double s, double theta, double r_base, double cap, const Pose& p) const {
    double r = r_base;
    if (p.bulge_mm != 0.0) {
        const double ds = (s - kBulgeSMm) / kBulgeSigmaSMm;
        const double dt = (std::cos(theta - kBulgeTheta) - 1.0) /
                          (kBulgeSigmaTheta * kBulgeSigmaTheta);  // von Mises: periodic in theta
        r += p.bulge_mm * cap * std::exp(-0.5 * ds * ds + dt);
    }
    const Vec3 w(0.0, r * std::cos(theta), r * std::sin(theta));
    Vec3 x;
    if (p.kappa == 0.0 || s <= kElbowSMm) {
        x = Vec3(s - kMidMm, 0.0, 0.0) + w;
    } else {
        // Past the elbow the cross-section turns with the axis: its component in the bend plane
        // follows the arc's normal, the one across the plane stays.
        const Vec3 e1 = Vec3::UnitX();
        const Vec3 bn = e1.cross(kBendDir);
        const double arc = std::min(s, kElbowSMm + kElbowLenMm) - kElbowSMm;
        const double phi = p.kappa * arc;
        const double c = std::cos(phi), sn = std::sin(phi);
        Vec3 centre = (kElbowSMm - kMidMm + sn / p.kappa) * e1 + ((1.0 - c) / p.kappa) * kBendDir;
        if (s > kElbowSMm + kElbowLenMm)
            centre += (s - kElbowSMm - kElbowLenMm) * (c * e1 + sn * kBendDir);
        const Vec3 q = -sn * e1 + c * kBendDir;
        x = centre + w.dot(kBendDir) * q + w.dot(bn) * bn;
    }
    return p.A * x + p.o;
}

// Fabric (u, v) [squares] -> 3D: u along the axis from the cuff, v around from the front, both at
// the rest square size (v by arc length at the rest radius, so squares are square at rest).
Vec3 SceneData::fabric_point(double u, double v, const Pose& p) const {
    const double s = s0 + u * config.square_mm;
    const double r = rest_radius_mm(s);
    return surface(s, v * config.square_mm / r, r, 1.0, p);
}

void SceneData::arm_positions(const Pose& p, std::vector<Vec3>& pos) const {
    pos.resize(arm_vertices.size());
    for (size_t i = 0; i < arm_vertices.size(); ++i) {
        const ArmVertex& a = arm_vertices[i];
        pos[i] = surface(a.s, a.theta, a.r_base, a.cap, p);
    }
}

void SceneData::occluder_positions(const Pose& p, std::vector<Vec3>& pos) const {
    pos.resize(occ_unit.size());
    for (size_t i = 0; i < occ_unit.size(); ++i)
        pos[i] = p.occ_c + p.occ_R * occ_unit[i].cwiseProduct(kOccluderSemiAxesMm);
}

// ---- Building the model ----

// Flips triangles whose winding disagrees with `outward` (a direction away from the inside).
template <class Outward>
void orient_outward(const std::vector<Vec3>& pos, std::vector<Tri>& tris, Outward outward) {
    for (Tri& t : tris) {
        const Vec3 n = (pos[t[1]] - pos[t[0]]).cross(pos[t[2]] - pos[t[0]]);
        const Vec3 centroid = (pos[t[0]] + pos[t[1]] + pos[t[2]]) / 3.0;
        if (n.dot(outward(centroid)) < 0.0)
            std::swap(t[1], t[2]);
    }
}

void build_arm_mesh(Model& m) {
    const double sq = m.config.square_mm;
    const int n = m.cells;
    const double s1 = m.s0 + m.n_u * sq;
    struct Row {
        double s, cap;
        bool suit;
        int k;  // u = k / n on suit rows
    };
    std::vector<Row> rows;
    constexpr int kCapRings = 10;
    for (int k = 1; k <= kCapRings; ++k) {  // shoulder-side cap, from the pole outwards
        const double a = 0.5 * kPi * k / kCapRings;
        rows.push_back({k == kCapRings ? 0.0 : -kCapMm * std::cos(a), std::sin(a), false, 0});
    }
    const int n_pre = std::max(1, static_cast<int>(std::ceil(m.s0 / 2.5)));
    for (int k = 1; k < n_pre; ++k)
        rows.push_back({m.s0 * k / n_pre, 1.0, false, 0});
    for (int k = 0; k <= m.n_u * n; ++k)
        rows.push_back({m.s0 + (static_cast<double>(k) / n) * sq, 1.0, true, k});
    const int n_post = std::max(1, static_cast<int>(std::ceil((kArmLengthMm - s1) / 2.5)));
    for (int k = 1; k <= n_post; ++k)
        rows.push_back({s1 + (kArmLengthMm - s1) * k / n_post, 1.0, false, 0});
    for (int k = kCapRings - 1; k >= 1; --k) {  // wrist-side cap, towards the pole
        const double a = 0.5 * kPi * k / kCapRings;
        rows.push_back({kArmLengthMm + kCapMm * std::cos(a), std::sin(a), false, 0});
    }

    // Around: the suit's columns at v = -v_half + j/n (arc length at the rest radius), then the
    // skin at the back, closing the ring.
    constexpr int kBackCells = 32;
    const int n_suit_cols = 2 * m.v_half * n;  // cells; columns 0..n_suit_cols are suit columns
    const int ring = n_suit_cols + kBackCells;
    std::vector<ArmVertex>& verts = m.arm_vertices;
    verts.clear();
    verts.push_back({-kCapMm, 0.0, 0.0, 0.0, -1.0f, 0.0f});  // shoulder pole
    for (const Row& row : rows) {
        const double r_theta = rest_radius_mm(std::clamp(row.s, m.s0, s1));
        const double r_base = rest_radius_mm(row.s) * row.cap;
        const double theta_edge = m.v_half * sq / r_theta;
        for (int j = 0; j < ring; ++j) {
            double theta;
            float v = 0.0f;
            if (j <= n_suit_cols) {
                const double vv = -m.v_half + static_cast<double>(j) / n;
                theta = vv * sq / r_theta;
                v = static_cast<float>(vv);
            } else {
                theta = theta_edge + (j - n_suit_cols) * (kTwoPi - 2.0 * theta_edge) / kBackCells;
            }
            const float u = row.suit ? static_cast<float>(static_cast<double>(row.k) / n) : -1.0f;
            verts.push_back({row.s, theta, r_base, row.cap, u, v});
        }
    }
    const int pole_end = static_cast<int>(verts.size());
    verts.push_back({kArmLengthMm + kCapMm, 0.0, 0.0, 0.0, -1.0f, 0.0f});  // wrist pole

    m.arm_tris.clear();
    m.arm_material.clear();
    const auto idx = [&](size_t r, int j) { return 1 + static_cast<int>(r) * ring + (j % ring); };
    for (int j = 0; j < ring; ++j) {
        m.arm_tris.push_back({0, idx(0, j), idx(0, j + 1)});
        m.arm_material.push_back(kSkin);
    }
    for (size_t r = 0; r + 1 < rows.size(); ++r) {
        const bool suit_row = rows[r].suit && rows[r + 1].suit;
        for (int j = 0; j < ring; ++j) {
            const uint8_t mat = suit_row && j < n_suit_cols ? kSuit : kSkin;
            m.arm_tris.push_back({idx(r, j), idx(r + 1, j), idx(r + 1, j + 1)});
            m.arm_tris.push_back({idx(r, j), idx(r + 1, j + 1), idx(r, j + 1)});
            m.arm_material.push_back(mat);
            m.arm_material.push_back(mat);
        }
    }
    const size_t last = rows.size() - 1;
    for (int j = 0; j < ring; ++j) {
        m.arm_tris.push_back({pole_end, idx(last, j + 1), idx(last, j)});
        m.arm_material.push_back(kSkin);
    }

    // Winding: outward = away from the axis point at the centroid's s (in the straight rest pose
    // the local x coordinate is s - mid).
    Pose straight;
    std::vector<Vec3> pos;
    m.arm_positions(straight, pos);
    orient_outward(pos, m.arm_tris, [](const Vec3& c) { return Vec3(0.0, c.y(), c.z()); });
}

void build_occluder_mesh(Model& m) {
    constexpr int kLat = 32, kLon = 64;
    m.occ_unit.clear();
    m.occ_tris.clear();
    m.occ_unit.push_back(Vec3(0, 0, -1));
    for (int i = 1; i < kLat; ++i) {
        const double phi = -0.5 * kPi + kPi * i / kLat;
        for (int j = 0; j < kLon; ++j) {
            const double lam = kTwoPi * j / kLon;
            m.occ_unit.push_back(
                Vec3(std::cos(phi) * std::cos(lam), std::cos(phi) * std::sin(lam), std::sin(phi)));
        }
    }
    m.occ_unit.push_back(Vec3(0, 0, 1));
    const int top = static_cast<int>(m.occ_unit.size()) - 1;
    const auto idx = [](int ring, int j) { return 1 + ring * kLon + (j % kLon); };
    for (int j = 0; j < kLon; ++j)
        m.occ_tris.push_back({0, idx(0, j), idx(0, j + 1)});
    for (int r = 0; r + 1 < kLat - 1; ++r) {
        for (int j = 0; j < kLon; ++j) {
            m.occ_tris.push_back({idx(r, j), idx(r + 1, j), idx(r + 1, j + 1)});
            m.occ_tris.push_back({idx(r, j), idx(r + 1, j + 1), idx(r, j + 1)});
        }
    }
    for (int j = 0; j < kLon; ++j)
        m.occ_tris.push_back({top, idx(kLat - 2, j + 1), idx(kLat - 2, j)});
    orient_outward(m.occ_unit, m.occ_tris, [](const Vec3& c) { return c; });
}

// Value noise on a lattice: smooth, seeded, in [-1, 1].
double value_noise(double x, double y, uint64_t seed) {
    const double fx = std::floor(x), fy = std::floor(y);
    const auto lattice = [&](double ix, double iy) {
        const uint64_t h = splitmix64(
            seed ^ splitmix64(static_cast<uint64_t>(static_cast<int64_t>(ix) * 73856093LL ^
                                                    static_cast<int64_t>(iy) * 19349663LL)));
        return 2.0 * unit_double(h) - 1.0;
    };
    const double tx = smooth01(x - fx), ty = smooth01(y - fy);
    const double a = lattice(fx, fy), b = lattice(fx + 1, fy);
    const double c = lattice(fx, fy + 1), d = lattice(fx + 1, fy + 1);
    return (a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty;
}

struct WallRect {
    double cx, cy, hx, hy, level;
};

// The wall behind the arm, as seen by one camera: low-frequency clutter (value noise and soft-edged
// boxes) with no checker pattern. The wall is one plane seen by both cameras, so it is consistent
// between the views. Evaluated once per scene.
cv::Mat render_background(const Model& m, const Camera& cam, uint64_t seed) {
    const int w = cam.width, h = cam.height;
    constexpr int kStep = 4;  // wall coordinates are smooth in the pixel: sample, then interpolate
    const int gw = (w - 1) / kStep + 2, gh = (h - 1) / kStep + 2;
    std::vector<cv::Point2d> grid;
    grid.reserve(static_cast<size_t>(gw) * gh);
    for (int j = 0; j < gh; ++j)
        for (int i = 0; i < gw; ++i)
            grid.emplace_back(i * kStep, j * kStep);
    const cv::Matx33d K(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
    const cv::Matx<double, 1, 5> D(cam.k1, cam.k2, cam.p1, cam.p2, cam.k3);
    std::vector<cv::Point2d> norm;
    cv::undistortPoints(grid, norm, K, D);
    std::vector<cv::Point2d> wall(norm.size());
    const Mat3 left_to_rig = m.rig_to_left.transpose();
    const Vec3 origin_rig = left_to_rig * cam.centre + m.left_centre_rig;
    for (size_t i = 0; i < norm.size(); ++i) {
        const Vec3 d_rig = left_to_rig * (cam.R.transpose() * Vec3(norm[i].x, norm[i].y, 1.0));
        const double lambda = (kWallDistanceMm - origin_rig.z()) / d_rig.z();
        const Vec3 x = origin_rig + lambda * d_rig;
        wall[i] = cv::Point2d(x.x(), x.y());
    }

    std::mt19937_64 rng(splitmix64(seed ^ 0x5CE11E5ull));
    const auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * unit_double(rng()); };
    std::vector<WallRect> rects(18);
    for (WallRect& r : rects)
        r = {uniform(-1100, 1100), uniform(-850, 850), uniform(40, 260), uniform(30, 200),
             uniform(-0.16, 0.16)};
    const uint64_t noise_seed = splitmix64(seed ^ 0xBACC600Dull);

    // The texture is smooth at the scale of a pixel: evaluated at half resolution, at the centres
    // of 2x2 pixel blocks, then interpolated up (cv::resize's pixel-centre convention).
    const int hw = (w + 1) / 2, hh = (h + 1) / 2;
    cv::Mat half(hh, hw, CV_32F);
    for (int j = 0; j < hh; ++j) {
        float* row = half.ptr<float>(j);
        const double y = std::min(2.0 * j + 0.5, h - 1.0);
        const int gy = std::min(static_cast<int>(y) / kStep, gh - 2);
        const double ty = (y - gy * kStep) / kStep;
        for (int i = 0; i < hw; ++i) {
            const double x = std::min(2.0 * i + 0.5, w - 1.0);
            const int gx = std::min(static_cast<int>(x) / kStep, gw - 2);
            const double tx = (x - gx * kStep) / kStep;
            const cv::Point2d& a = wall[static_cast<size_t>(gy) * gw + gx];
            const cv::Point2d& b = wall[static_cast<size_t>(gy) * gw + gx + 1];
            const cv::Point2d& c = wall[static_cast<size_t>(gy + 1) * gw + gx];
            const cv::Point2d& d = wall[static_cast<size_t>(gy + 1) * gw + gx + 1];
            const double X = (a.x + (b.x - a.x) * tx) * (1 - ty) + (c.x + (d.x - c.x) * tx) * ty;
            const double Y = (a.y + (b.y - a.y) * tx) * (1 - ty) + (c.y + (d.y - c.y) * tx) * ty;
            double albedo = 0.5 + 0.10 * value_noise(X / 400.0, Y / 400.0, noise_seed) +
                            0.06 * value_noise(X / 160.0, Y / 160.0, noise_seed + 1) +
                            0.035 * value_noise(X / 60.0, Y / 60.0, noise_seed + 2);
            for (const WallRect& r : rects) {
                // Soft edges (6 mm, about 7 px): out of focus at 2.3 m.
                const double inside = smooth01((r.hx - std::abs(X - r.cx)) / 6.0 + 0.5) *
                                      smooth01((r.hy - std::abs(Y - r.cy)) / 6.0 + 0.5);
                albedo += r.level * inside;
            }
            row[i] = static_cast<float>(255.0 * 0.7 * std::clamp(albedo, 0.05, 0.95));
        }
    }
    cv::Mat img;
    cv::resize(half, img, cv::Size(2 * hw, 2 * hh), 0, 0, cv::INTER_LINEAR);
    return img(cv::Rect(0, 0, w, h)).clone();
}

void build_rig(Model& m) {
    const int w = m.config.image_size.width, h = m.config.image_size.height;
    const double scale = w / 1456.0;  // same field of view at any resolution (as with binning)
    StereoCalibration& c = m.calib;
    c.image_size = m.config.image_size;
    const double f1 = kFocalPx1456 * scale, f2 = (kFocalPx1456 - 7.0) * scale;
    c.M1 = cv::Matx33d(f1, 0, 0.5 * (w - 1) + 6.3 * scale, 0, f1 * 1.0004,
                       0.5 * (h - 1) - 4.1 * scale, 0, 0, 1);
    c.M2 = cv::Matx33d(f2, 0, 0.5 * (w - 1) - 5.2 * scale, 0, f2 * 1.0002,
                       0.5 * (h - 1) + 3.7 * scale, 0, 0, 1);
    c.D1 = (cv::Mat_<double>(1, 5) << -0.081, 0.118, 0.00042, -0.00031, -0.021);
    c.D2 = (cv::Mat_<double>(1, 5) << -0.074, 0.097, -0.00027, 0.00048, -0.012);

    // Rig frame: x right, y down, z forward; the cameras verge on the arm's centre.
    const Vec3 c_left(-0.5 * kBaselineMm, 0, 0), c_right(0.5 * kBaselineMm, 0, 0);
    m.rest_O_rig = Vec3(0, 10, kArmDistanceMm);
    const Mat3 R_left = look_at(c_left, m.rest_O_rig);
    // The right camera is mounted slightly off (a real rig is never perfectly aligned).
    const Mat3 R_right =
        rot_z(0.25 * kDegToRad) * rot_x(0.15 * kDegToRad) * look_at(c_right, m.rest_O_rig);
    m.rig_to_left = R_left;
    m.left_centre_rig = c_left;
    const Mat3 R = R_right * R_left.transpose();
    const Vec3 T = R_right * (c_left - c_right);
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j)
            c.R(i, j) = R(i, j);
        c.T_mm[i] = T(i);
    }
    m.light_left = R_left * (Vec3(0, -60, 0) - c_left);

    // The arm at rest: along the rig's x, turned a little out of the image plane and tilted in it.
    Mat3 local_to_rig;
    local_to_rig.col(0) = Vec3(1, 0, 0);   // axis
    local_to_rig.col(1) = Vec3(0, 0, -1);  // front, towards the rig
    local_to_rig.col(2) = Vec3(0, 1, 0);   // down
    m.rest_R_rig = rot_y(8.0 * kDegToRad) * rot_z(-5.0 * kDegToRad) * local_to_rig;

    for (int v = 0; v < 2; ++v) {
        Camera& cam = m.cam[v];
        cam.R = v == 0 ? Mat3::Identity() : R;
        cam.t = v == 0 ? Vec3::Zero() : T;
        cam.centre = -cam.R.transpose() * cam.t;
        const cv::Matx33d& K = c.intrinsics(v);
        const cv::Mat& D = c.distortion(v);
        cam.fx = K(0, 0);
        cam.fy = K(1, 1);
        cam.cx = K(0, 2);
        cam.cy = K(1, 2);
        cam.k1 = D.at<double>(0);
        cam.k2 = D.at<double>(1);
        cam.p1 = D.at<double>(2);
        cam.p2 = D.at<double>(3);
        cam.k3 = D.at<double>(4);
        cam.width = w;
        cam.height = h;
        const double rx = std::max(cam.cx, w - 1 - cam.cx) / cam.fx;
        const double ry = std::max(cam.cy, h - 1 - cam.cy) / cam.fy;
        cam.r2_max = monotonic_r2(cam.k1, cam.k2, cam.k3, std::hypot(rx, ry));
    }
}

// ---- Rasterisation ----

int64_t floor_div_subpixel(int64_t v) {
    return v >> kSubpixelBits;  // arithmetic shift: floor for negatives too
}
int64_t ceil_div_subpixel(int64_t v) {
    return -((-v) >> kSubpixelBits);
}

void project_vertices(const Camera& cam, const std::vector<Vec3>& pos,
                      const std::vector<Vec3>* normals, const Vec3& light,
                      std::vector<ScreenVertex>& out) {
    out.resize(pos.size());
    for (size_t i = 0; i < pos.size(); ++i) {
        double px = 0, py = 0, z = 0;
        ScreenVertex& s = out[i];
        s.ok = cam.project(pos[i], px, py, z);
        if (!s.ok)
            continue;
        s.x = std::llround(px * kSubpixel);
        s.y = std::llround(py * kSubpixel);
        s.z = static_cast<float>(z);
        s.shade = 1.0f;
        if (normals != nullptr) {
            // Lambert with the lamp: falls off towards grazing angles (the lamp is beside the
            // cameras).
            const double cosine = (*normals)[i].dot((light - pos[i]).normalized());
            s.shade = static_cast<float>(kAmbient + (1.0 - kAmbient) * std::max(0.0, cosine));
        }
    }
}

// Vertex normals: area-weighted sums of the face normals.
void vertex_normals(const std::vector<Vec3>& pos, const std::vector<Tri>& tris,
                    std::vector<Vec3>& normals) {
    normals.assign(pos.size(), Vec3::Zero());
    for (const Tri& t : tris) {
        const Vec3 n = (pos[t[1]] - pos[t[0]]).cross(pos[t[2]] - pos[t[0]]);
        for (int k = 0; k < 3; ++k)
            normals[t[k]] += n;
    }
    for (Vec3& n : normals) {
        const double len = n.norm();
        n = len > 0 ? Vec3(n / len) : Vec3(0, 0, -1);
    }
}

bool front_facing(const std::vector<Vec3>& pos, const Tri& t, const Vec3& eye) {
    const Vec3 n = (pos[t[1]] - pos[t[0]]).cross(pos[t[2]] - pos[t[0]]);
    return n.dot(eye - pos[t[0]]) > 0.0;
}

// Triangle scan conversion. Pixel centres are at integer coordinates (OpenCV's convention);
// vertices are snapped to 1/256 px so the edge functions are exact integers, and a tie rule fills
// a pixel on a shared edge exactly once: no cracks, no double blending.
struct TriSetup {
    int64_t x[3], y[3];  // snapped, positively oriented
    double X[3], Y[3];   // the same in px
    int order[3];        // which input vertex is at each position
};

bool setup_triangle(const ScreenVertex* const sv[3], TriSetup& s) {
    for (int k = 0; k < 3; ++k) {
        s.x[k] = sv[k]->x;
        s.y[k] = sv[k]->y;
        s.order[k] = k;
    }
    int64_t area = (s.x[1] - s.x[0]) * (s.y[2] - s.y[0]) - (s.x[2] - s.x[0]) * (s.y[1] - s.y[0]);
    if (area == 0)
        return false;
    if (area < 0) {
        std::swap(s.x[1], s.x[2]);
        std::swap(s.y[1], s.y[2]);
        std::swap(s.order[1], s.order[2]);
    }
    for (int k = 0; k < 3; ++k) {
        s.X[k] = static_cast<double>(s.x[k]) / kSubpixel;
        s.Y[k] = static_cast<double>(s.y[k]) / kSubpixel;
    }
    return true;
}

template <class OnPixel>
void scan_triangle(const TriSetup& s, int w, int h, OnPixel on_pixel) {
    const int64_t* x = s.x;
    const int64_t* y = s.y;
    const int64_t min_x = std::max<int64_t>(0, ceil_div_subpixel(std::min({x[0], x[1], x[2]})));
    const int64_t max_x =
        std::min<int64_t>(w - 1, floor_div_subpixel(std::max({x[0], x[1], x[2]})));
    const int64_t min_y = std::max<int64_t>(0, ceil_div_subpixel(std::min({y[0], y[1], y[2]})));
    const int64_t max_y =
        std::min<int64_t>(h - 1, floor_div_subpixel(std::max({y[0], y[1], y[2]})));
    if (min_x > max_x || min_y > max_y)
        return;
    // Edge k runs from vertex k+1 to k+2 (opposite vertex k): E = dx (py - ay) - dy (px - ax) is
    // >= 0 inside. Ties go to edges with dy > 0 (or dy == 0, dx < 0): the same edge seen from the
    // neighbouring triangle runs the other way and so loses them.
    int64_t dx[3], dy[3], e_row[3];
    const int64_t p0x = min_x * (int64_t{1} << kSubpixelBits);
    const int64_t p0y = min_y * (int64_t{1} << kSubpixelBits);
    for (int k = 0; k < 3; ++k) {
        const int a = (k + 1) % 3, b = (k + 2) % 3;
        dx[k] = x[b] - x[a];
        dy[k] = y[b] - y[a];
        const bool include_ties = dy[k] > 0 || (dy[k] == 0 && dx[k] < 0);
        e_row[k] = dx[k] * (p0y - y[a]) - dy[k] * (p0x - x[a]) + (include_ties ? 0 : -1);
    }
    const int64_t step = int64_t{1} << kSubpixelBits;
    for (int64_t py = min_y; py <= max_y; ++py) {
        int64_t e0 = e_row[0], e1 = e_row[1], e2 = e_row[2];
        for (int64_t px = min_x; px <= max_x; ++px) {
            if ((e0 | e1 | e2) >= 0)
                on_pixel(static_cast<int>(px), static_cast<int>(py));
            e0 -= dy[0] * step;
            e1 -= dy[1] * step;
            e2 -= dy[2] * step;
        }
        for (int k = 0; k < 3; ++k)
            e_row[k] += dx[k] * step;
    }
}

// Plane through three values at the setup's vertices: gradient (gx, gy) [per px].
void plane_gradient(const TriSetup& s, const double f[3], double& gx, double& gy) {
    const double x1 = s.X[1] - s.X[0], y1 = s.Y[1] - s.Y[0];
    const double x2 = s.X[2] - s.X[0], y2 = s.Y[2] - s.Y[0];
    const double det = x1 * y2 - x2 * y1;
    if (det < 1e-4) {  // a sliver: no meaningful gradient
        gx = gy = 0.0;
        return;
    }
    const double f1 = f[1] - f[0], f2 = f[2] - f[0];
    gx = (f1 * y2 - f2 * y1) / det;
    gy = (x1 * f2 - x2 * f1) / det;
}

// Antialiasing: the pixel integrates the checker with a Gaussian response of kPixelSigmaPx (the
// pixel aperture, microlenses, charge diffusion), with (u, v) affine in the neighbourhood. Being
// isotropic, its response to a straight line is exact whatever the line's direction: the normal
// distribution function of the distance to the line. Where both lines are near (at a corner) the
// product of the two would be exact only for perpendicular lines, so those few pixels get the
// bivariate form (one variable in closed form, the other by quadrature). All of it is symmetric
// about the lines: corners stay exactly where the geometry puts them.
constexpr double kPixelSigmaPx = 0.5;
constexpr double kLineReachPx = 4.0 * kPixelSigmaPx;  // beyond this a line's effect is < 3e-5

struct LineFilter {
    double value;  // filtered square wave (+1 where floor(u) is even), in [-1, 1]
    bool near;     // the nearest line is within reach
};

// inv_g = 1 / |grad u| [px per unit of u].
LineFilter filter_square_wave(double u, double inv_g) {
    const double k = std::floor(u + 0.5);
    const double sign = (static_cast<int64_t>(k) & 1) != 0 ? -1.0 : 1.0;
    const double d = (u - k) * inv_g;  // signed distance to the line [px]
    if (!(std::abs(d) < kLineReachPx))
        return {u >= k ? sign : -sign, false};
    return {sign * std::erf(d * (1.0 / (kPixelSigmaPx * std::sqrt(2.0)))), true};
}

// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre polynomial).
constexpr int kGaussN = 16;
struct GaussLegendre {
    double x[kGaussN], w[kGaussN];
    GaussLegendre() {
        for (int i = 0; i < kGaussN; ++i) {
            double z = std::cos(kPi * (i + 0.75) / (kGaussN + 0.5)), dp = 1.0;
            for (int it = 0; it < 100; ++it) {
                double p0 = 1.0, p1 = z;
                for (int k = 2; k <= kGaussN; ++k) {
                    const double p2 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p0) / k;
                    p0 = p1;
                    p1 = p2;
                }
                dp = kGaussN * (z * p1 - p0) / (z * z - 1.0);
                const double step = p1 / dp;
                z -= step;
                if (std::abs(step) < 1e-15)
                    break;
            }
            x[i] = z;
            w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
        }
    }
};
const GaussLegendre kGauss;

double normal_cdf(double x) {
    return 0.5 * std::erfc(-x / std::sqrt(2.0));
}

// E[sign(a + Z1) sign(b + rho Z1 + sqrt(1 - rho^2) Z2)] for independent standard normals: the
// Gaussian-filtered product of two step functions whose unit normals have inner product rho, at
// standardised signed distances a and b. Integrated over Z1 in closed form for Z2.
double two_line_filter(double a, double b, double rho) {
    const double s = std::sqrt(std::max(0.0, 1.0 - rho * rho));
    if (s < 0.05)  // (nearly) parallel lines: not a corner, the product is as good
        return (2.0 * normal_cdf(a) - 1.0) * (2.0 * normal_cdf(b) - 1.0);
    const auto integrate = [&](double lo, double hi) {
        if (hi <= lo)
            return 0.0;
        const double mid = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
        double sum = 0;
        for (int i = 0; i < kGaussN; ++i) {
            const double z = mid + half * kGauss.x[i];
            const double g = 2.0 * normal_cdf((b + rho * z) / s) - 1.0;
            sum += kGauss.w[i] * std::exp(-0.5 * z * z) * g;
        }
        return sum * half / std::sqrt(2.0 * kPi);
    };
    constexpr double kTail = 7.0;
    const double split = std::clamp(-a, -kTail, kTail);
    return integrate(split, kTail) - integrate(-kTail, split);
}

// Fraction of white seen by the pixel whose centre is at fabric (u, v) in triangle t.
double checker_coverage(double u, double v, const RasterTri& t) {
    const LineFilter fu = filter_square_wave(u, t.inv_gu);
    const LineFilter fv = filter_square_wave(v, t.inv_gv);
    if (!(fu.near && fv.near))
        return 0.5 + 0.5 * fu.value * fv.value;
    const double ku = std::floor(u + 0.5), kv = std::floor(v + 0.5);
    const double su = (static_cast<int64_t>(ku) & 1) != 0 ? -1.0 : 1.0;
    const double sv = (static_cast<int64_t>(kv) & 1) != 0 ? -1.0 : 1.0;
    const double e = two_line_filter((u - ku) * t.inv_gu * (1.0 / kPixelSigmaPx),
                                     (v - kv) * t.inv_gv * (1.0 / kPixelSigmaPx), t.rho);
    return 0.5 + 0.5 * su * sv * e;
}

// True if the segment from `from` to `to` passes through the occluder (ellipsoid).
bool occluder_hides(const Pose& p, const Vec3& from, const Vec3& to) {
    const Vec3 a = (p.occ_R.transpose() * (from - p.occ_c)).cwiseQuotient(kOccluderSemiAxesMm);
    const Vec3 b = (p.occ_R.transpose() * (to - p.occ_c)).cwiseQuotient(kOccluderSemiAxesMm);
    const Vec3 d = b - a;
    const double qa = d.dot(d), qb = 2.0 * a.dot(d), qc = a.dot(a) - 1.0;
    const double disc = qb * qb - 4.0 * qa * qc;
    if (qa <= 0.0 || disc <= 0.0)
        return false;
    const double root = std::sqrt(disc);
    const double l1 = (-qb - root) / (2.0 * qa), l2 = (-qb + root) / (2.0 * qa);
    return l2 > 0.0 && l1 < 1.0;
}

uint64_t noise_seed(uint64_t seed, uint64_t frame_index, int view) {
    return splitmix64(splitmix64(seed) ^ splitmix64(frame_index + 0x1000193ull) ^
                      splitmix64(static_cast<uint64_t>(view) + 0x7F4A7C15ull));
}

// Per-thread working buffers, reused between calls: fresh multi-megabyte allocations cost more
// than the rendering (page faults). Every buffer is fully rewritten before use, so results never
// depend on earlier calls.
struct Scratch {
    std::vector<Vec3> arm_pos, arm_n, occ_pos, occ_n;
    std::vector<ScreenVertex> arm_sv, occ_sv;
    std::vector<RasterTri> rtris;
    cv::Mat1f depth, img, blurred, noise;
    cv::Mat1i ids;
    cv::Rect dirty;  // where depth and ids may differ from their reset values
    std::vector<Vec3> gt_pos;
    std::vector<ScreenVertex> gt_sv;
    cv::Mat1f gt_depth[2];
    cv::Rect gt_dirty[2];
};

// Brings a buffer to `size`, all `value`: only the part the previous use may have written is reset
// (a full reset after reallocation), which saves rewriting megabytes of untouched background.
template <class T>
void reset_buffer(cv::Mat_<T>& buf, cv::Size size, cv::Rect& dirty, T value) {
    if (buf.size() != size) {
        buf.create(size);
        buf.setTo(value);
    } else if (dirty.area() > 0) {
        buf(dirty & cv::Rect(0, 0, size.width, size.height)).setTo(value);
    }
    dirty = cv::Rect();
}

// The pixels a triangle can touch (a conservative box, clipped to the image).
cv::Rect triangle_box(const TriSetup& s, int w, int h) {
    const int64_t x0 = std::min({s.x[0], s.x[1], s.x[2]}) >> kSubpixelBits;
    const int64_t x1 = (std::max({s.x[0], s.x[1], s.x[2]}) >> kSubpixelBits) + 1;
    const int64_t y0 = std::min({s.y[0], s.y[1], s.y[2]}) >> kSubpixelBits;
    const int64_t y1 = (std::max({s.y[0], s.y[1], s.y[2]}) >> kSubpixelBits) + 1;
    const int64_t cx0 = std::clamp<int64_t>(x0, 0, w), cx1 = std::clamp<int64_t>(x1 + 1, 0, w);
    const int64_t cy0 = std::clamp<int64_t>(y0, 0, h), cy1 = std::clamp<int64_t>(y1 + 1, 0, h);
    return cv::Rect(static_cast<int>(cx0), static_cast<int>(cy0), static_cast<int>(cx1 - cx0),
                    static_cast<int>(cy1 - cy0));
}

Scratch& scratch() {
    thread_local Scratch s;
    return s;
}

void render_view(const Model& m, int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out) {
    const Camera& cam = m.cam[view];
    const int w = cam.width, h = cam.height;
    const Pose p = m.pose_at(t_ns);

    Scratch& k = scratch();
    std::vector<Vec3>&arm_pos = k.arm_pos, &arm_n = k.arm_n, &occ_pos = k.occ_pos, &occ_n = k.occ_n;
    m.arm_positions(p, arm_pos);
    vertex_normals(arm_pos, m.arm_tris, arm_n);
    std::vector<ScreenVertex>&arm_sv = k.arm_sv, &occ_sv = k.occ_sv;
    project_vertices(cam, arm_pos, &arm_n, m.light_left, arm_sv);
    if (p.occluder) {
        m.occluder_positions(p, occ_pos);
        vertex_normals(occ_pos, m.occ_tris, occ_n);
        project_vertices(cam, occ_pos, &occ_n, m.light_left, occ_sv);
    }

    cv::Mat1f& depth = k.depth;
    cv::Mat1i& ids = k.ids;
    cv::Rect dirty = k.dirty;
    reset_buffer(depth, cv::Size(w, h), dirty, std::numeric_limits<float>::infinity());
    reset_buffer(ids, cv::Size(w, h), k.dirty, -1);
    std::vector<RasterTri>& rtris = k.rtris;
    rtris.clear();

    const auto draw = [&](const std::vector<Vec3>& pos, const std::vector<Tri>& tris,
                          const std::vector<ScreenVertex>& sv, const ArmVertex* fabric,
                          const std::vector<uint8_t>* material) {
        for (size_t ti = 0; ti < tris.size(); ++ti) {
            const Tri& t = tris[ti];
            if (!sv[t[0]].ok || !sv[t[1]].ok || !sv[t[2]].ok)
                continue;
            if (!front_facing(pos, t, cam.centre))
                continue;
            const ScreenVertex* const v3[3] = {&sv[t[0]], &sv[t[1]], &sv[t[2]]};
            TriSetup setup;
            if (!setup_triangle(v3, setup))
                continue;
            const int id = static_cast<int>(rtris.size());
            const double zs[3] = {v3[setup.order[0]]->z, v3[setup.order[1]]->z,
                                  v3[setup.order[2]]->z};
            double zx, zy;
            plane_gradient(setup, zs, zx, zy);
            k.dirty |= triangle_box(setup, w, h);
            bool any = false;
            scan_triangle(setup, w, h, [&](int px, int py) {
                const float z =
                    static_cast<float>(zs[0] + zx * (px - setup.X[0]) + zy * (py - setup.Y[0]));
                float& d = depth(py, px);
                if (z < d) {
                    d = z;
                    ids(py, px) = id;
                    any = true;
                }
            });
            if (!any)
                continue;
            RasterTri rt{};
            rt.x0 = setup.X[0];
            rt.y0 = setup.Y[0];
            const uint8_t mat =
                material != nullptr ? (*material)[ti] : static_cast<uint8_t>(kOccluder);
            rt.material = mat;
            double ls[3];
            for (int k = 0; k < 3; ++k)
                ls[k] = v3[setup.order[k]]->shade;
            double lx, ly;
            plane_gradient(setup, ls, lx, ly);
            rt.l0 = static_cast<float>(ls[0]);
            rt.lx = static_cast<float>(lx);
            rt.ly = static_cast<float>(ly);
            if (mat == kSuit) {
                double us[3], vs[3];
                for (int k = 0; k < 3; ++k) {
                    const ArmVertex& a = fabric[t[setup.order[k]]];
                    us[k] = a.u;
                    vs[k] = a.v;
                }
                rt.u0 = us[0];
                rt.v0 = vs[0];
                plane_gradient(setup, us, rt.ux, rt.uy);
                plane_gradient(setup, vs, rt.vx, rt.vy);
                const double gu = std::sqrt(rt.ux * rt.ux + rt.uy * rt.uy);
                const double gv = std::sqrt(rt.vx * rt.vx + rt.vy * rt.vy);
                rt.inv_gu = 1.0 / std::max(gu, 1e-12);
                rt.inv_gv = 1.0 / std::max(gv, 1e-12);
                rt.rho = (rt.ux * rt.vx + rt.uy * rt.vy) * rt.inv_gu * rt.inv_gv;
            }
            rtris.push_back(rt);
        }
    };
    draw(arm_pos, m.arm_tris, arm_sv, m.arm_vertices.data(), &m.arm_material);
    if (p.occluder)
        draw(occ_pos, m.occ_tris, occ_sv, nullptr, nullptr);

    // Shading: albedo (the antialiased checker on the suit) times the interpolated lighting.
    cv::Mat1f& img = k.img;
    img.create(h, w);
    const cv::Mat1f& background = m.background[view];
    for (int y = 0; y < h; ++y) {
        const int* id_row = ids[y];
        const float* bg_row = background[y];
        float* row = img[y];
        const bool in_rows = y >= k.dirty.y && y < k.dirty.y + k.dirty.height;
        if (!in_rows) {
            std::copy(bg_row, bg_row + w, row);
            continue;
        }
        for (int x = 0; x < w; ++x) {
            const int id = id_row[x];
            if (id < 0) {
                row[x] = bg_row[x];
                continue;
            }
            const RasterTri& t = rtris[static_cast<size_t>(id)];
            const double dx = x - t.x0, dy = y - t.y0;
            const double light = std::clamp(t.l0 + t.lx * dx + t.ly * dy, 0.0, 1.0);
            double albedo = kSkinAlbedo;
            if (t.material == kSuit) {
                const double u = t.u0 + t.ux * dx + t.uy * dy;
                const double v = t.v0 + t.vx * dx + t.vy * dy;
                albedo = kBlackAlbedo + (kWhiteAlbedo - kBlackAlbedo) * checker_coverage(u, v, t);
            } else if (t.material == kOccluder) {
                albedo = kOccluderAlbedo;
            }
            row[x] = static_cast<float>(255.0 * albedo * light);
        }
    }

    const cv::Mat1f* final_img = &img;
    if (m.config.photometric_effects && m.config.blur_sigma_px > 0.0) {
        cv::GaussianBlur(img, k.blurred, cv::Size(0, 0), m.config.blur_sigma_px,
                         m.config.blur_sigma_px, cv::BORDER_REPLICATE);
        final_img = &k.blurred;
    }
    if (m.config.photometric_effects && m.config.noise_sigma > 0.0) {
        k.noise.create(h, w);
        cv::RNG rng(noise_seed(m.config.seed, frame_index, view));
        rng.fill(k.noise, cv::RNG::NORMAL, 0.0, m.config.noise_sigma);
        cv::add(*final_img, k.noise, out, cv::noArray(), CV_8U);  // adds and rounds in one pass
    } else {
        final_img->convertTo(out, CV_8U);
    }
}

}  // namespace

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
    }
    return "unknown";
}

std::optional<Scenario> scenario_from_name(std::string_view name) {
    for (Scenario s : {Scenario::rest, Scenario::bulge, Scenario::occlusion, Scenario::fast,
                       Scenario::flexion}) {
        if (name == scenario_name(s))
            return s;
    }
    return std::nullopt;
}

std::vector<std::string> scenario_names() {
    return {"rest", "bulge", "occlusion", "fast", "flexion"};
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
        build_rig(*m);
        const double sq = config.square_mm;
        m->cells = std::clamp(static_cast<int>(std::ceil(sq / 2.5)), 4, 16);  // cells ~2.5 mm
        m->n_u = static_cast<int>(std::floor((kArmLengthMm - 2.0 * kSuitMinSkinMm) / sq));
        m->s0 = 0.5 * (kArmLengthMm - m->n_u * sq);
        double r_min = std::numeric_limits<double>::infinity();
        for (double s = m->s0; s <= m->s0 + m->n_u * sq; s += 1.0)
            r_min = std::min(r_min, rest_radius_mm(s));
        m->v_half = static_cast<int>(std::floor((kPi - kSuitBackGapRad) * r_min / sq));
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

FabricInfo SuitScene::fabric() const {
    FabricInfo f;
    f.square_mm = model_->config.square_mm;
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
        // [px] around a corner that must be seen: the X-corner detector's outer ring (7/5 of its
        // radius of 5 px) and one more for its bilinear samples.
        constexpr double kSeenPx = 8.0;
        // A fabric point at (fu, fv) is seen in a view: in the image (corners: by the margin),
        // facing the camera, hidden neither by the occluder nor by the arm itself.
        auto surface_point_visible = [&](int view, double fu, double fv, bool with_margin) {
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
            if (facing <= kFacingCos || (p.occluder && occluder_hides(p, cam.centre, x)))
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
        out.reserve(static_cast<size_t>(m.n_u - 1) * (2 * m.v_half - 1));
        for (int u = 1; u < m.n_u; ++u) {
            for (int v = -(m.v_half - 1); v <= m.v_half - 1; ++v) {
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
