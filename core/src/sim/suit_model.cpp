// SPDX-License-Identifier: Apache-2.0
#include "suit_model.hpp"

namespace skincap::core::scene_detail {

namespace {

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

// The bend plane of the elbow: mostly up in the image, a little towards the cameras.
const Vec3 kBendDir = Vec3(0.0, std::sin(20.0 * kDegToRad), -std::cos(20.0 * kDegToRad));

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

}  // namespace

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
        case Scenario::seam:
            motion = rot_x(seam_roll_deg(t) * kDegToRad);  // about the axis: the seam comes round
            break;
        case Scenario::stress: {
            const StressParams& sp = stress;
            motion = rot_x(stress_roll_deg(sp, t) * kDegToRad);
            const double f =
                0.5 * (1.0 - std::cos(kTwoPi * t / sp.flex_period_s + sp.flex_phase_rad));
            if (sp.flex_deg > 0.0 && f > 0.0) {
                p.kappa = sp.flex_deg * kDegToRad * f / kElbowLenMm;
                p.bulge_mm = 12.0 * (sp.flex_deg / 50.0) * f;
            }
            for (int i = 0; i < 3; ++i) {
                shift_rig[i] =
                    sp.shift_amp_mm[i] *
                    (std::sin(kTwoPi * t / sp.shift_period_s[i] + sp.shift_phase_rad[i]) -
                     std::sin(sp.shift_phase_rad[i]));
            }
            // The occluder crosses the view once, from beyond one edge to beyond the other (the
            // field of view's half-width at its depth, the half baseline and its own size).
            const double tau = (t - sp.occluder_start_s) / sp.occluder_duration_s;
            if (tau >= 0.0 && tau <= 1.0) {
                p.occluder = true;
                const double z = sp.occluder_depth_mm;
                const double half_view = z * 0.5 * kSensorWidthPx / kFocalPx1456 + 150.0;
                occ_c_rig = Vec3(sp.occluder_direction * half_view * (2.0 * tau - 1.0),
                                 sp.occluder_y_mm + 20.0 * std::sin(kPi * tau), z);
                occ_R_rig = rot_z(0.4) * rot_y(0.3 * std::sin(kTwoPi * tau));
            }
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

// Open suit: v by arc length at the rest radius (squares are square at rest). Closed: the tube of
// fabric has `around` squares whatever the radius, stretched where the arm is thicker.
double SceneData::fabric_theta(double v, double r_rest_mm) const {
    return around > 0 ? v * kTwoPi / around : v * config.square_mm / r_rest_mm;
}

// Fabric (u, v) [squares] -> 3D: u along the axis from the cuff, v around from the front, u at the
// rest square size.
Vec3 SceneData::fabric_point(double u, double v, const Pose& p) const {
    const double s = s0 + u * config.square_mm;
    const double r = rest_radius_mm(s);
    return surface(s, fabric_theta(v, r), r, 1.0, p);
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

    // Around: the suit's columns at v = -v_half + j/n, then (open suit) the skin at the back,
    // closing the ring. A closed suit's last column (v = v_half) is its first again, at the very
    // same theta: the seam, where v jumps by `around` (each triangle needs its own affine v).
    constexpr int kBackCells = 32;
    const bool closed = m.around > 0;
    const int n_suit_cols = 2 * m.v_half * n;  // cells; columns 0..n_suit_cols are suit columns
    const int ring = closed ? n_suit_cols + 1 : n_suit_cols + kBackCells;  // vertices per row
    const int ring_cells = closed ? n_suit_cols : ring;
    std::vector<ArmVertex>& verts = m.arm_vertices;
    verts.clear();
    m.arm_twins.clear();
    verts.push_back({-kCapMm, 0.0, 0.0, 0.0, -1.0f, 0.0f});  // shoulder pole
    for (const Row& row : rows) {
        const double r_theta = rest_radius_mm(std::clamp(row.s, m.s0, s1));
        const double r_base = rest_radius_mm(row.s) * row.cap;
        const double theta_edge = m.v_half * sq / r_theta;
        if (closed)
            m.arm_twins.emplace_back(static_cast<int>(verts.size()),
                                     static_cast<int>(verts.size()) + n_suit_cols);
        for (int j = 0; j < ring; ++j) {
            double theta;
            float v = 0.0f;
            if (j <= n_suit_cols) {
                const double vv = -m.v_half + static_cast<double>(j) / n;
                theta = m.fabric_theta(closed && j == n_suit_cols ? -m.v_half : vv, r_theta);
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
    for (int j = 0; j < ring_cells; ++j) {
        m.arm_tris.push_back({0, idx(0, j), idx(0, j + 1)});
        m.arm_material.push_back(kSkin);
    }
    for (size_t r = 0; r + 1 < rows.size(); ++r) {
        const bool suit_row = rows[r].suit && rows[r + 1].suit;
        for (int j = 0; j < ring_cells; ++j) {
            const uint8_t mat = suit_row && j < n_suit_cols ? kSuit : kSkin;
            m.arm_tris.push_back({idx(r, j), idx(r + 1, j), idx(r + 1, j + 1)});
            m.arm_tris.push_back({idx(r, j), idx(r + 1, j + 1), idx(r, j + 1)});
            m.arm_material.push_back(mat);
            m.arm_material.push_back(mat);
        }
    }
    const size_t last = rows.size() - 1;
    for (int j = 0; j < ring_cells; ++j) {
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
    const bool stress = m.config.scenario == Scenario::stress;
    const StressParams& sp = m.stress;
    if (stress) {
        c.D1 = (cv::Mat_<double>(1, 5) << sp.k1[0], sp.k2[0], sp.p1[0], sp.p2[0], 0.0);
        c.D2 = (cv::Mat_<double>(1, 5) << sp.k1[1], sp.k2[1], sp.p1[1], sp.p2[1], 0.0);
    } else {
        c.D1 = (cv::Mat_<double>(1, 5) << -0.081, 0.118, 0.00042, -0.00031, -0.021);
        c.D2 = (cv::Mat_<double>(1, 5) << -0.074, 0.097, -0.00027, 0.00048, -0.012);
    }

    // Rig frame: x right, y down, z forward; the cameras verge on the arm's centre.
    const Vec3 c_left(-0.5 * kBaselineMm, 0, 0), c_right(0.5 * kBaselineMm, 0, 0);
    m.rest_O_rig = Vec3(0, 10, stress ? sp.distance_mm : kArmDistanceMm);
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
    if (stress) {
        const Vec3 lamp(sp.lamp_rig_mm[0], sp.lamp_rig_mm[1], sp.lamp_rig_mm[2]);
        m.light_left = R_left * (lamp - c_left);
        m.light_ref_mm = (m.rest_O_rig - lamp).norm();
    }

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
        if (stress) {
            // The brightness ramp: ramp_min at one edge, 1 at the opposite one.
            const double a = sp.ramp_angle_rad[v], dx = std::cos(a), dy = std::sin(a);
            const double span = std::abs(dx) * (w - 1) + std::abs(dy) * (h - 1);
            m.ramp[v].create(h, w);
            for (int y = 0; y < h; ++y) {
                float* row = m.ramp[v][y];
                for (int x = 0; x < w; ++x) {
                    const double along =
                        0.5 +
                        ((x - 0.5 * (w - 1)) * dx + (y - 0.5 * (h - 1)) * dy) / std::max(span, 1.0);
                    row[x] = static_cast<float>(1.0 - (1.0 - sp.ramp_min[v]) * (1.0 - along));
                }
            }
        }
    }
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

}  // namespace skincap::core::scene_detail
