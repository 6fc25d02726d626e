// SPDX-License-Identifier: Apache-2.0
#include "raster.hpp"

namespace skincap::core::scene_detail {

namespace {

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

uint64_t noise_seed(uint64_t seed, uint64_t frame_index, int view) {
    return splitmix64(splitmix64(seed) ^ splitmix64(frame_index + 0x1000193ull) ^
                      splitmix64(static_cast<uint64_t>(view) + 0x7F4A7C15ull));
}

}  // namespace

void project_vertices(const Camera& cam, const std::vector<Vec3>& pos,
                      const std::vector<Vec3>* normals, const Vec3& light,
                      std::vector<ScreenVertex>& out, double falloff_ref_mm) {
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
            if (falloff_ref_mm > 0.0) {
                const double falloff =
                    falloff_ref_mm * falloff_ref_mm / (light - pos[i]).squaredNorm();
                s.shade = static_cast<float>((kAmbient + (1.0 - kAmbient) * std::max(0.0, cosine)) *
                                             falloff);
            } else {
                s.shade = static_cast<float>(kAmbient + (1.0 - kAmbient) * std::max(0.0, cosine));
            }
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
    for (const auto& [a, b] : m.arm_twins)  // a closed suit's seam: one surface, one normal
        arm_n[a] = arm_n[b] = (arm_n[a] + arm_n[b]).normalized();
    std::vector<ScreenVertex>&arm_sv = k.arm_sv, &occ_sv = k.occ_sv;
    project_vertices(cam, arm_pos, &arm_n, m.light_left, arm_sv, m.light_ref_mm);
    if (p.occluder) {
        m.occluder_positions(p, occ_pos);
        vertex_normals(occ_pos, m.occ_tris, occ_n);
        project_vertices(cam, occ_pos, &occ_n, m.light_left, occ_sv, m.light_ref_mm);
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

    if (!m.ramp[view].empty())
        cv::multiply(img, m.ramp[view], img);  // the stress scenario's brightness ramp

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

}  // namespace skincap::core::scene_detail
