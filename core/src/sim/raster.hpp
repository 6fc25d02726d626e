// SPDX-License-Identifier: Apache-2.0
// The simulated scene's rasteriser (scene.cpp's private parts): triangle scan conversion on a
// 1/256 px grid, the analytically antialiased checker, and one camera's image of the scene at a
// time. The ground truth's depth maps (scene.cpp) use the same scan conversion.
#pragma once

#include "suit_model.hpp"

namespace skincap::core::scene_detail {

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

// falloff_ref_mm > 0: the light falls off as (falloff_ref_mm / distance to the lamp)^2.
void project_vertices(const Camera& cam, const std::vector<Vec3>& pos,
                      const std::vector<Vec3>* normals, const Vec3& light,
                      std::vector<ScreenVertex>& out, double falloff_ref_mm = 0.0);

// Vertex normals: area-weighted sums of the face normals.
void vertex_normals(const std::vector<Vec3>& pos, const std::vector<Tri>& tris,
                    std::vector<Vec3>& normals);

bool front_facing(const std::vector<Vec3>& pos, const Tri& t, const Vec3& eye);

inline int64_t floor_div_subpixel(int64_t v) {
    return v >> kSubpixelBits;  // arithmetic shift: floor for negatives too
}
inline int64_t ceil_div_subpixel(int64_t v) {
    return -((-v) >> kSubpixelBits);
}

// Triangle scan conversion. Pixel centres are at integer coordinates (OpenCV's convention);
// vertices are snapped to 1/256 px so the edge functions are exact integers, and a tie rule fills
// a pixel on a shared edge exactly once: no cracks, no double blending.
struct TriSetup {
    int64_t x[3], y[3];  // snapped, positively oriented
    double X[3], Y[3];   // the same in px
    int order[3];        // which input vertex is at each position
};

bool setup_triangle(const ScreenVertex* const sv[3], TriSetup& s);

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
void plane_gradient(const TriSetup& s, const double f[3], double& gx, double& gy);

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
cv::Rect triangle_box(const TriSetup& s, int w, int h);

// This thread's buffers.
Scratch& scratch();

// One view's image at t_ns (frame_index seeds its noise) into out.
void render_view(const Model& m, int view, int64_t t_ns, uint64_t frame_index, cv::Mat& out);

}  // namespace skincap::core::scene_detail
