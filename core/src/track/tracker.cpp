// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/track/tracker.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <tuple>
#include <unordered_map>
#include <unordered_set>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "skincap/core/track/hole_filling.hpp"
#include "skincap/core/track/one_view.hpp"
#include "skincap/core/track/triangulation.hpp"

namespace skincap::core {
namespace {

const cv::Point2i kStep[4] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};  // MeshTopology's neighbour order

int64_t uv_key(cv::Point2i p) {
    return (int64_t(p.x) << 32) ^ uint32_t(p.y);
}

// A set of uv keys for one frame, reused between frames: open addressing in a power-of-two table,
// cleared through the slots it used, so it allocates only while it grows and looks a key up in
// constant time (a lattice's border, which the extension walks, has thousands of corners on a
// full suit).
class UvKeySet {
  public:
    void clear() {
        for (size_t s : used_)
            slots_[s] = kEmpty;
        used_.clear();
    }
    // False if key was already in the set.
    bool insert(int64_t key) {
        if (slots_.size() < 2 * (used_.size() + 1))
            grow();
        const size_t mask = slots_.size() - 1;
        for (size_t h = slot_of(key) & mask;; h = (h + 1) & mask) {
            if (slots_[h] == key)
                return false;
            if (slots_[h] == kEmpty) {
                slots_[h] = key;
                used_.push_back(h);
                return true;
            }
        }
    }

  private:
    static constexpr int64_t kEmpty = INT64_MIN;  // no grid coordinate maps to it (|u| < 2^31)
    static size_t slot_of(int64_t key) {
        return size_t((uint64_t(key) * 0x9E3779B97F4A7C15ull) >> 32);
    }
    void grow() {
        std::vector<int64_t> keys;
        keys.reserve(used_.size());
        for (size_t s : used_)
            keys.push_back(slots_[s]);
        slots_.assign(std::max<size_t>(64, slots_.size() * 2), kEmpty);
        used_.clear();
        for (int64_t k : keys)
            insert(k);
    }
    std::vector<int64_t> slots_;
    std::vector<size_t> used_;
};

double dist(const cv::Point3d& a, const cv::Point3d& b) {
    return cv::norm(a - b);
}

constexpr uint16_t kNoAngle = 0xFFFF;

// The same kind of X-corner: bright-sector bisectors (half-turn binary angles) within 45 degrees.
// An edge neighbour's is 90 degrees off. Polarity (the bisector's quadrant) would flip when the
// fabric turns in the image past 45 degrees (an elbow flexing): the angle is followed instead.
bool same_kind(uint16_t a, uint16_t b) {
    int d = std::abs(int(a) - int(b)) % 32768;
    d = std::min(d, 32768 - d);
    return d < 8192;
}

}  // namespace

const char* track_stage_name(TrackStage s) {
    switch (s) {
        case TrackStage::refine:
            return "refine";
        case TrackStage::triangulate:
            return "triangulate";
        case TrackStage::validate:
            return "validate";
        case TrackStage::occlusion:
            return "occlusion";
        case TrackStage::extend:
            return "extend";
    }
    return "?";
}

struct Tracker::Impl {
    StereoCalibration calib;
    TrackerParams prm;
    NormalizedView nv[2];
    cv::Matx33d E;
    double f_right = 1;
    cv::Vec3d rvec[2], tvec[2];
    double mu = 0, sigma = 0;  // sigma floored by elasticity
    uint64_t frames = 0;

    std::shared_ptr<const MeshTopology> topo;
    std::unordered_set<int64_t> known;             // uv keys of the topology
    std::unordered_map<int64_t, size_t> index_of;  // uv key -> vertex
    // The key of a grid corner: wrapped across a closed sleeve's seam (the rest model's period),
    // so that the corner the lattice reaches going around is the one it started from.
    int64_t key(cv::Point2i uv) const { return uv_key(topo->wrapped(uv)); }
    // Each vertex's track, carried from frame to frame. Indexed by vertex (the topology's order);
    // positions in the left camera's frame.
    struct VertexTrack {
        // Per view: where the corner is in the image and what kind of X-corner it is.
        struct View {
            std::vector<int8_t> polarity;        // X-corner polarity at rest (+1/-1, 0 unknown)
            std::vector<uint16_t> bright_angle;  // last bright-sector bisector, kNoAngle unknown
            // After the last frame [px]: the corner where found, else its prediction or the
            // projection of its estimate (tracking guidance, paper 6.5).
            std::vector<cv::Point2f> px;
            std::vector<cv::Point2f> px_prev;  // the same, the frame before [px]
            std::vector<uint8_t> found;        // found on its X-corner in the last frame
            std::vector<uint8_t> found_prev;   // and in the frame before
            // Its image offset from each 4-neighbour (MeshTopology's order) when both were last
            // found [px]: where a corner is lost, its neighbours say where to look for it.
            std::vector<std::array<cv::Point2f, 4>> nb_offset_px;
            std::vector<std::array<uint8_t, 4>> has_nb_offset_px;
        };
        std::vector<cv::Point3d> pos_last_mm;  // after the last frame: measured or estimated [mm]
        std::vector<cv::Point3d> pos_prev_mm;  // the frame before [mm]
        // pos_last_mm and pos_prev_mm were both measured (state 0): the velocity pos_last_mm -
        // pos_prev_mm [mm/frame] predicts the next position.
        std::vector<uint8_t> has_motion;
        std::vector<uint8_t> state_last;  // VertexState in the last frame
        // Last accepted length of the +u and +v edges [mm], and the frame it was measured in.
        std::vector<std::array<float, 2>> edge_len_mm;
        std::vector<std::array<uint64_t, 2>> edge_len_frame;
        // pos_i - pos_j per 4-neighbour j when both were last valid [mm].
        std::vector<std::array<cv::Point3f, 4>> nb_offset_mm;
        std::vector<std::array<uint8_t, 4>> has_nb_offset_mm;
        // Frames since it was last measured: state 0, or 1 (on its ray in one view) (0: the last
        // frame; saturates; kLongGap unknown).
        std::vector<uint16_t> unmeasured;
        static constexpr uint16_t kLongGap = 0xffff;
        std::array<View, 2> view;

        void clear() {
            pos_last_mm.clear(), pos_prev_mm.clear(), has_motion.clear(), state_last.clear();
            edge_len_mm.clear(), edge_len_frame.clear();
            nb_offset_mm.clear(), has_nb_offset_mm.clear(), unmeasured.clear();
            for (View& w : view) {
                w.polarity.clear(), w.bright_angle.clear(), w.px.clear(), w.px_prev.clear();
                w.found.clear(), w.found_prev.clear();
                w.nb_offset_px.clear(), w.has_nb_offset_px.clear();
            }
        }
        // A vertex seen at X (found in both views at p), with no motion yet.
        void add(const cv::Point3d& X, const cv::Point2f p[2], const int8_t polarity[2],
                 const uint16_t angle[2]) {
            pos_last_mm.push_back(X);
            pos_prev_mm.push_back(X);
            has_motion.push_back(0);
            for (size_t v = 0; v < 2; ++v) {
                View& w = view[v];
                w.polarity.push_back(polarity[v]);
                w.bright_angle.push_back(angle[v]);
                w.px.push_back(p[v]);
                w.px_prev.push_back(p[v]);
                w.found.push_back(1);
                w.found_prev.push_back(0);
                w.nb_offset_px.push_back({});
                w.has_nb_offset_px.push_back({0, 0, 0, 0});
            }
            state_last.push_back(0);
            edge_len_mm.push_back({0.f, 0.f});
            edge_len_frame.push_back({0, 0});
            nb_offset_mm.push_back({});
            has_nb_offset_mm.push_back({0, 0, 0, 0});
            unmeasured.push_back(0);
        }
        // Vertex j found again at X (at p in both views) by the lattice's growth, with no motion.
        void refound(size_t j, const cv::Point3d& X, const cv::Point2f p[2],
                     const uint16_t angle[2]) {
            pos_last_mm[j] = pos_prev_mm[j] = X;
            has_motion[j] = 0;
            state_last[j] = 0;
            unmeasured[j] = 0;
            for (size_t v = 0; v < 2; ++v) {
                View& w = view[v];
                w.bright_angle[j] = angle[v];
                w.px[j] = w.px_prev[j] = p[v];
                w.found[j] = 1;
                w.found_prev[j] = 0;
            }
        }
    };
    VertexTrack vt;

    // This frame's per-vertex results, stage by stage (scratch: sized to the vertices tracked this
    // frame, reused between frames).
    struct VertexFrame {
        struct View {
            std::vector<cv::Point2f> pred_px;  // predicted image point [px] (refine)
            std::vector<XCornerFix> fix;       // the X-corner search's result there (refine)
            // normalized (undistorted) px where found in both views, else NaN (triangulate)
            std::vector<cv::Point2d> normalized;
        };
        std::array<View, 2> view;
        std::vector<cv::Point3d> pos_pred_mm;  // 3D prediction, constant velocity [mm] (predict)
        std::vector<uint8_t> triangulated;     // found in both views and triangulated
        std::vector<cv::Point3d> pos_tri_mm;   // where triangulated [mm]
        std::vector<uint8_t> valid;            // passed the validity criterion (validate)
        std::vector<uint8_t> state;            // VertexState (occlusion)
        std::vector<cv::Point3d> pos_mm;       // measured (state 0) or estimated (1, 2) [mm]
    };
    VertexFrame cur;

    // A fix is this vertex's corner if it is of the kind last seen there (or, before any was seen,
    // of the rest pose's polarity).
    bool kind_ok(int v, size_t i, const XCornerFix& f) const {
        if (!f.found || !facing[size_t(v)][i])
            return false;
        const uint16_t b = vt.view[size_t(v)].bright_angle[i];
        if (b != kNoAngle)
            return same_kind(f.corner.bright_angle, b);
        return vt.view[size_t(v)].polarity[i] == 0 ||
               f.corner.polarity == vt.view[size_t(v)].polarity[i];
    }

    // Scratch of the lattice extension (extend), kept between frames: clear() keeps the capacity,
    // so a frame allocates nothing there once the sizes settle.
    struct ExtendProposal {
        cv::Point2i uv;
        size_t from;          // the border corner it continues from
        float step_px;        // length of the step continued, in the left view [px]
        bool curved;          // predicted along the arc through three corners of the line
        int32_t refind = -1;  // the vertex already there (not found this frame), or -1: a new one
    };
    static constexpr int kExtendPasses = 4;    // rows that may join in one frame
    static constexpr int kBriefGapFrames = 4;  // validate(): an isolated corner estimated this long
    // validate(): an estimate found again where it was put after at most this many frames.
    static constexpr int kEstimateGapFrames = 30;
    // validate(): a one-view estimate found again within this fraction of its shortest image edge
    // in both views.
    static constexpr float kRefindImageFraction = 0.3f;
    // estimate_occluded(): how far a one-view group without a valid corner in it may move from
    // its prediction, in squares.
    static constexpr double kFloatingJumpFraction = 0.5;
    std::vector<cv::Point3d> ext_pred_mm;  // per proposal: the continued line [mm]
    std::vector<ExtendProposal> ext_props;
    UvKeySet ext_proposed;                                 // uv keys proposed this frame
    std::array<std::vector<cv::Point2f>, 2> ext_where;     // per view, per proposal: predicted [px]
    std::vector<XCornerFix> ext_left_fix;                  // per proposal: left view search
    std::vector<uint8_t> ext_left_loose, ext_right_loose;  // their ext_search looseness
    std::vector<size_t> ext_left_ok;                       // proposals the left view found
    std::vector<cv::Point2f> ext_right_where;              // and their right view predictions [px]
    std::vector<XCornerFix> ext_right_fix;                 // per ext_left_ok: right view search
    std::vector<cv::Point2d> ext_one;                      // one point to normalize
    // The extension's searches this frame, per view, sorted by key: a pass after one where a
    // corner joined proposes mostly what the last pass searched and found nothing at, and a
    // search is a pure function of the image, the point, the window and the ring.
    struct SearchKey {  // the point's bits (a NaN prediction must order too)
        uint32_t x, y;
        uint8_t radius, small;
        static SearchKey of(cv::Point2f at, uint8_t radius, uint8_t small) {
            SearchKey k{0, 0, radius, small};
            std::memcpy(&k.x, &at.x, sizeof k.x);
            std::memcpy(&k.y, &at.y, sizeof k.y);
            return k;
        }
        bool operator<(const SearchKey& o) const {
            return std::tie(x, y, radius, small) < std::tie(o.x, o.y, o.radius, o.small);
        }
        bool operator==(const SearchKey& o) const {
            return x == o.x && y == o.y && radius == o.radius && small == o.small;
        }
    };
    struct SearchMemo {
        SearchKey key;
        XCornerFix fix;
        uint8_t loose = 0;  // found only with the grazing checks
        bool operator<(const SearchMemo& o) const { return key < o.key; }
    };
    std::array<std::vector<SearchMemo>, 2> ext_memo;
    std::vector<size_t> ext_miss;
    std::vector<cv::Point2f> ext_miss_where;
    std::vector<uint8_t> ext_miss_radius, ext_miss_small, ext_miss_grazing, ext_miss_loose;
    std::vector<XCornerFix> ext_miss_fix;
    // Per search of ext_search: the square there in the image (the continued step, and the
    // corner it continues from's step across), NaN where not known; kGrazing where the line it
    // continues turns away from the view (turning_away), else 0.
    std::vector<std::array<cv::Point2f, 2>> each_side;
    std::vector<uint8_t> each_grazing;
    // Whether proposal p of this extension pass (ext_props), step_px from the corner it
    // continues in view v's image, is where its line turns away from view v at a grazing angle.
    bool turning_away(int v, size_t p, float step_px) const;
    // The direction k of a proposal's step from the corner it continues from (3 where no step
    // of the grid reaches its uv: a proposal across a closed sleeve's seam).
    int step_dir(const ExtendProposal& pr) const {
        int dir = 0;
        while (dir < 3 && key(topo->grid_uv[pr.from] + kStep[dir]) != key(pr.uv))
            ++dir;
        return dir;
    }
    // refine_each and small_ring_fallback for the extension's searches in view v (windows and
    // rings in each_radius, each_small), answered from ext_memo where searched this frame.
    // loose: per search, 1 where only the grazing checks found it.
    bool ext_search(int v, const cv::Mat& img, const std::vector<cv::Point2f>& where,
                    std::vector<XCornerFix>& out, std::vector<uint8_t>& loose);

    // Which side of the lattice faces the cameras: the sign of (+u step) x (+v step) . (camera -
    // corner) at rest (0 until the first frame). A corner whose predicted surface faces away from
    // a view cannot be seen there, whatever an X-corner search finds where its estimate projects
    // (the front of a sleeve that turned it to the back).
    cv::Point3d centre_mm[2];
    int normal_sign = 0;
    std::array<std::vector<uint8_t>, 2> facing;  // per view, per vertex, this frame (predict)
    // Per view and vertex, this frame: kGrazing where the corner was found in that view in the
    // last frame and its predicted surface faces that camera at grazing_above_deg to
    // grazing_below_deg.
    std::array<std::vector<uint8_t>, 2> grazing;
    // Per view and vertex, this frame: its predicted surface faces that camera at
    // kAffineAboveDeg to kAffineBelowDeg (where the affine search may find it; a corner under an
    // occluder or past the outline is not looked for so).
    static constexpr double kAffineAboveDeg = 55.0, kAffineBelowDeg = 80.0;
    std::array<std::vector<uint8_t>, 2> oblique;
    void predict_facing();

    // Grazing angles: the small ring's parameters, and per view and vertex the shortest edge to a
    // lattice neighbour when both were last found [px] (NaN: none known).
    XCornerParams small_xc;
    // The small ring's checks loosened for a corner turning away
    // (TrackerParams::grazing_above_deg).
    XCornerParams grazing_xc;
    // The same with TrackerParams::extension_min_response, for the extension's searches (the
    // grazing set where the line it continues turns away from the view; extend_pass).
    XCornerParams faint_xc, faint_small_xc, faint_grazing_xc;
    // cos(TrackerParams::grazing_above_deg), cos(grazing_below_deg); equal: never grazing.
    double grazing_cos[2] = {1, 1};
    // refine_each's per-search flags: which parameter set (kGrazing only with kSmallRing).
    static constexpr uint8_t kSmallRing = 1, kFaint = 2, kGrazing = 4;
    std::array<std::vector<float>, 2> short_px;
    // Scratch of refine_each.
    std::vector<uint8_t> each_radius, each_small;
    std::vector<size_t> each_idx;
    std::vector<cv::Point2f> each_where;
    std::vector<XCornerFix> each_fix;

    // For the optical-flow fallback: the last frame's images, and at half resolution (made when
    // the fallback runs: it rarely does, and halving both images every frame cost 5 % of a frame).
    std::array<cv::Mat, 2> prev_img;
    std::array<cv::Mat, 2> prev_half;
    std::array<bool, 2> prev_half_made{};
    cv::Mat cur_half;

    // Scratch, kept between frames (no allocation once sizes settle).
    std::vector<cv::Point2d> proj;
    std::vector<cv::Point2f> retry_pred, lk_in, lk_out;
    std::vector<size_t> retry_idx, lk_idx;
    std::vector<size_t> both_idx;      // triangulate: found in both views
    std::vector<cv::Point2d> both_px;  // triangulate: their px in one view, then normalized
    std::vector<uint8_t> queued;
    std::vector<uint8_t> anchored;  // validate: state 0 last frame, found near its prediction
    std::vector<uint8_t> far_only;  // validate: every edge passed, only far from its estimate
    std::vector<XCornerFix> retry_fix;
    std::vector<uchar> lk_status;
    std::vector<float> lk_err, vx, vy;
    std::vector<int> unknown_of, comp;
    std::vector<int8_t> ov_view,
        ov_first;                 // estimate_occluded: the view per corner, before pruning
    std::vector<uint8_t> pinned;  // estimate_occluded: held by one edge and its bend
    std::vector<size_t> cand, stack, members, guide_idx;  // scratch of the occlusion stage
    std::vector<cv::Point3d> guide_pts;
    std::vector<cv::Point2f> guide_at;
    std::vector<cv::Point3f> fill_prev, fill_cur;
    std::vector<uint8_t> fill_prev_known, fill_cur_known, filled;
    HoleFiller filler;
    int newton_iterations = 0;  // the most one solve took this frame

    void estimate_occluded(const MeshTopology& T, size_t n);

    void add_vertex(const cv::Point3d& X, const cv::Point2f p[2], const int8_t polarity[2],
                    const uint16_t angle[2]) {
        vt.add(X, p, polarity, angle);
    }

    double epipolar_px(const cv::Point2d& l, const cv::Point2d& r) const {
        const cv::Vec3d line = E * cv::Vec3d(l.x, l.y, 1);
        const double n = std::hypot(line[0], line[1]);
        return n > 0 ? std::abs(line.dot(cv::Vec3d(r.x, r.y, 1))) / n * f_right : 1e9;
    }

    // The paper's band (1) for an edge; last: its length in the last two frames (0: none).
    // An edge tracked from frame to frame may stretch past the band (the outer side of a bending
    // elbow stretches by 30 %, and a corner whose edges fail drops out of the lattice for as long
    // as the stretch lasts): it is held to twice the band and to its own continuity instead, at
    // most a quarter of a square a frame, as a tracker that slipped to the next corner changes
    // its edges by a good part of a square at once.
    bool edge_ok(double d, float last) const {
        const double band = prm.validity_c * sigma;
        if (last <= 0.f)
            return d >= mu - band && d <= mu + band;
        if (d < mu - 2.0 * band || d > mu + 2.0 * band)
            return false;
        const double change = std::abs(d - double(last));
        return change <= prm.max_edge_change_mm &&
               ((d >= mu - band && d <= mu + band) || change <= 0.25 * mu);
    }
    // An edge without a recent length of its own (a corner that joins or is found again) where
    // the fabric is stretched past the band: it may match ref_mm, the recent length of a parallel
    // edge next to it (parallel_len), within twice the band.
    bool stretched_edge_ok(double d, double ref_mm) const {
        const double band = 2.0 * prm.validity_c * sigma;
        return ref_mm > 0 && d >= mu - band && d <= mu + band && std::abs(d - ref_mm) <= 0.2 * mu;
    }
    // The recent length (last two frames) of an edge parallel to i's edge in direction k, one
    // grid line over on either side; 0 if there is none.
    float parallel_len(size_t i, int k) const {
        const MeshTopology& T = *topo;
        for (int side : {(k + 1) % 4, (k + 3) % 4}) {
            const int32_t a = T.neighbours[i][size_t(side)];
            const int32_t b = a >= 0 ? T.neighbours[size_t(a)][size_t(k)] : -1;
            if (b < 0)
                continue;
            const size_t at = size_t(k < 2 ? a : b), e = size_t(k < 2 ? k : k - 2);
            if (frames - vt.edge_len_frame[at][e] <= 2 && vt.edge_len_mm[at][e] > 0.f)
                return vt.edge_len_mm[at][e];
        }
        return 0.f;
    }

    void project(int view, const std::vector<cv::Point3d>& X, std::vector<cv::Point2f>& out) {
        proj.clear();
        if (!X.empty()) {
            cv::projectPoints(X, rvec[view], tvec[view], cv::Mat(calib.intrinsics(view)),
                              calib.distortion(view), proj);
        }
        out.resize(X.size());
        for (size_t i = 0; i < X.size(); ++i)
            out[i] = cv::Point2f(proj[i]);
    }

    // The shortest image edge of vertex i in view v to a neighbour, when both were last found.
    float shortest_edge_px(int v, size_t i) const {
        float best = std::numeric_limits<float>::quiet_NaN();
        const auto& w = vt.view[size_t(v)];
        for (int k = 0; k < 4; ++k) {
            if (!w.has_nb_offset_px[i][size_t(k)])
                continue;
            const float d = float(cv::norm(w.nb_offset_px[i][size_t(k)]));
            if (!(d >= best))
                best = d;
        }
        return best;
    }
    bool small_squares(float short_side_px) const {
        return short_side_px < prm.small_ring_below_px;  // false for NaN
    }
    // The search window for a corner whose squares are short_side_px wide: within half a square
    // where they are small (the neighbour along the short side is of the other kind, but a window
    // that holds it lets its stronger response hide the corner).
    int window_for(int radius, float short_side_px) const {
        if (!small_squares(short_side_px))
            return radius;
        return std::clamp(int(0.45f * short_side_px), 2, radius);
    }
    // Refines each prediction with its own search window and parameters (flags: kSmallRing, the
    // ring of radius 3; kFaint, the extension's response threshold), one refine_xcorners call per
    // distinct pair; out[i] answers where[i].
    Status refine_each(const cv::Mat& img, const std::vector<cv::Point2f>& where,
                       const std::vector<uint8_t>& radius, const std::vector<uint8_t>& small,
                       std::vector<XCornerFix>& out);

    // Where the ring of radius 5 found nothing, the small one, in a window within half a square:
    // the X of a square that turns away is no longer point-symmetric as far out as 7 px before
    // its squares are narrow (a sleeve curves away under the outer ring). faint: kFaint for the
    // extension's searches. grazing: per where[i], kGrazing for a corner turning away (the
    // member grazing), else 0; null: none is. loose: per where[i], set to 1 where the grazing
    // checks found the corner (null: not kept).
    template <class ShortSide>
    Status small_ring_fallback(const cv::Mat& img, const std::vector<cv::Point2f>& where,
                               int radius, std::vector<XCornerFix>& fix, ShortSide short_side,
                               uint8_t faint = 0, const std::vector<uint8_t>* grazing = nullptr,
                               std::vector<uint8_t>* loose = nullptr) {
        fb_idx.clear();
        fb_where.clear();
        fb_radius.clear();
        for (size_t i = 0; i < where.size(); ++i) {
            if (fix[i].found || fix[i].reason == XCornerReject::outside_image)
                continue;
            const float sp = short_side(i);
            if (small_squares(sp))
                continue;  // searched with the small ring already
            fb_idx.push_back(i);
            fb_where.push_back(where[i]);
            fb_radius.push_back(uint8_t(std::isfinite(sp) ? std::clamp(int(0.45f * sp), 2, radius)
                                                          : std::min(radius, 3)));
        }
        if (fb_idx.empty())
            return {};
        fb_small.resize(fb_idx.size());
        for (size_t q = 0; q < fb_idx.size(); ++q)
            fb_small[q] = uint8_t(kSmallRing | faint | (grazing ? (*grazing)[fb_idx[q]] : 0));
        if (auto s = refine_each(img, fb_where, fb_radius, fb_small, fb_fix); !s)
            return s;
        for (size_t q = 0; q < fb_idx.size(); ++q) {
            if (!fb_fix[q].found)
                continue;
            fix[fb_idx[q]] = fb_fix[q];
            if (loose && (fb_small[q] & kGrazing))
                (*loose)[fb_idx[q]] = 1;
        }
        return {};
    }
    // Whether a square (its two sides in the image) is foreshortened enough for the affine
    // search: narrower than the small ring's bound, or half as wide one way as the other (60 deg
    // and more), and at most 64 px long.
    bool oblique_square(const cv::Point2f side[2]) const {
        const double l0 = cv::norm(side[0]), l1 = cv::norm(side[1]);
        if (!(l0 > 0 && l1 > 0 && l0 <= 64.0 && l1 <= 64.0))
            return false;
        const double cr = std::fabs(double(side[0].x) * side[1].y - double(side[0].y) * side[1].x);
        const double longer = std::max(l0, l1), narrow = cr / longer;
        return narrow < double(prm.small_ring_below_px) || longer >= 2.0 * narrow;
    }
    // Where neither ring found a corner: the search adapted to the local foreshortening
    // (refine_xcorners_affine) for each af_idx[q] with its square af_pred[q]; found fixes replace
    // fix[af_idx[q]].
    Status affine_search(const cv::Mat& img, std::vector<XCornerFix>& fix) {
        if (af_idx.empty())
            return {};
        if (auto s = refine_xcorners_affine(img, af_pred, kAffineSquarePx, kAffineSearchPx, af_fix,
                                            prm.xcorner);
            !s)
            return s;
        for (size_t q = 0; q < af_idx.size(); ++q) {
            if (af_fix[q].found)
                fix[af_idx[q]] = af_fix[q];
        }
        return {};
    }
    // The tracked corners' fallback: those turning away (oblique) and not found, the square
    // from their neighbours' predictions in this frame (a corner lost for a while has offsets
    // from when it was last seen).
    Status affine_fallback(int v, const cv::Mat& img) {
        const MeshTopology& T = *topo;
        auto& fix = cur.view[size_t(v)].fix;
        const auto& pp = cur.view[size_t(v)].pred_px;
        af_idx.clear();
        af_pred.clear();
        for (size_t i = 0; i < fix.size(); ++i) {
            if (fix[i].found || fix[i].reason == XCornerReject::outside_image ||
                !oblique[size_t(v)][i])
                continue;
            cv::Point2f side[2];
            bool ok = true;
            for (int a = 0; a < 2 && ok; ++a) {
                const int32_t f = T.neighbours[i][size_t(a)], b = T.neighbours[i][size_t(a + 2)];
                const bool hf = f >= 0 && std::isfinite(pp[size_t(f)].x);
                const bool hb = b >= 0 && std::isfinite(pp[size_t(b)].x);
                if (hf && hb)
                    side[a] = 0.5f * (pp[size_t(f)] - pp[size_t(b)]);
                else if (hf)
                    side[a] = pp[size_t(f)] - pp[i];
                else if (hb)
                    side[a] = pp[i] - pp[size_t(b)];
                else
                    ok = false;
            }
            if (!ok || !oblique_square(side))
                continue;
            af_idx.push_back(i);
            af_pred.push_back({pp[i], side[0], side[1]});
        }
        return affine_search(img, fix);
    }
    static constexpr int kAffineSquarePx = 28, kAffineSearchPx = 6;
    std::vector<size_t> af_idx;
    std::vector<XCornerAffinePrediction> af_pred;
    std::vector<XCornerFix> af_fix;
    std::vector<size_t> fb_idx;
    std::vector<cv::Point2f> fb_where;
    std::vector<uint8_t> fb_radius, fb_small;
    std::vector<XCornerFix> fb_fix;

    // The stages of Tracker::track, in order.
    Status check_images(const cv::Mat* img[2], uint64_t frame_index) const;
    void predict();
    Status refine(const cv::Mat* img[2], uint64_t frame_index);
    void predict_view(int v, int& radius);
    void retry_view(int v, const cv::Mat& img);
    void triangulate();
    void validate();
    void occlusion();
    bool lattice_motion(cv::Matx33d& R, cv::Vec3d& t) const;
    static constexpr size_t kMotionMinCorners = 6;  // lattice_motion()
    void update_state();
    void extend(const cv::Mat* img[2]);
    size_t extend_pass(const cv::Mat* img[2]);
    void keep_images(const cv::Mat* img[2]);
    void grade_precision(size_t n);
    void report(uint64_t frame_index, int64_t capture_ns, size_t n, MeshFrame& out) const;

    // Precision (issue 16, item 4; grade_precision): per vertex, this frame, 1 where it was
    // triangulated but its predicted error is above TrackerParams::state0_max_error_mm, so it goes
    // out in state 1. The image's localisation precision face-on [px], learnt from the epipolar
    // residuals of the corners triangulated facing both cameras (-1 until the first estimate).
    std::vector<uint8_t> reduced;
    // Per vertex, this frame: 1 where the extension joined it (or found it again) with a fix that
    // only the grazing checks accepted in a view; it goes out in state 1 in that frame. Bent
    // boundaries and half the response place such a fix 0.65-0.98 px from the corner's true
    // projection (stress seed 17, frame 70, the row at 68-69 deg). Stress seed 4 through the CLI
    // (120 frames), state-0 RMSE at 70-75 deg: 0.270 mm before the extension took the grazing
    // checks, 0.292 with such corners in state 0, 0.268 with them in state 1. Tracked corners
    // found so stay state 0 as graded: in state 1 they took the rest scenario's state-0 coverage
    // to 0.951.
    std::vector<uint8_t> loose;
    double sigma_px_face_on = -1;
    std::vector<double> grade_samples;
    std::vector<std::array<double, 2>> grade_growth;
    std::vector<uint8_t> grade_face_on;
    std::vector<double> grade_epi_px;  // tracked, triangulated: the pair's epipolar residual
};

Status Tracker::Impl::refine_each(const cv::Mat& img, const std::vector<cv::Point2f>& where,
                                  const std::vector<uint8_t>& radius,
                                  const std::vector<uint8_t>& small, std::vector<XCornerFix>& out) {
    const size_t n = where.size();
    bool uniform = true;
    for (size_t i = 1; i < n && uniform; ++i)
        uniform = radius[i] == radius[0] && small[i] == small[0];
    const XCornerParams* params[8] = {&prm.xcorner, &small_xc,   &faint_xc, &faint_small_xc,
                                      &prm.xcorner, &grazing_xc, &faint_xc, &faint_grazing_xc};
    if (n == 0 || uniform)
        return refine_xcorners(img, where, n ? radius[0] : 0, out, *params[n ? small[0] & 7 : 0]);
    out.resize(n);
    for (int sm = 0; sm < 8; ++sm) {
        for (int r = 0; r <= prm.max_search_radius_px; ++r) {
            each_idx.clear();
            each_where.clear();
            for (size_t i = 0; i < n; ++i) {
                if (radius[i] == r && small[i] == sm)
                    each_idx.push_back(i), each_where.push_back(where[i]);
            }
            if (each_idx.empty())
                continue;
            if (auto st = refine_xcorners(img, each_where, r, each_fix, *params[sm]); !st)
                return st;
            for (size_t q = 0; q < each_idx.size(); ++q)
                out[each_idx[q]] = each_fix[q];
        }
    }
    return {};
}

// Prediction per corner: its 2D constant velocity where it was found in the last two frames; the
// view's median motion where only in the last one; else its 3D prediction projected (guidance for
// corners that were hidden). The search window grows with the fastest motion.
void Tracker::Impl::predict_view(int v, int& radius) {
    const size_t n = topo->vertex_count();
    auto& pr = cur.view[size_t(v)].pred_px;
    const auto& p1 = vt.view[size_t(v)].px;
    const auto& p2 = vt.view[size_t(v)].px_prev;
    const auto& f1 = vt.view[size_t(v)].found;
    const auto& f2 = vt.view[size_t(v)].found_prev;
    radius = prm.min_search_radius_px;
    if (frames == 0) {
        pr = p1;  // the rest pose's own detections
        return;
    }
    vx.clear();
    vy.clear();
    for (size_t i = 0; i < n; ++i) {
        if (f1[i] && f2[i])
            vx.push_back(p1[i].x - p2[i].x), vy.push_back(p1[i].y - p2[i].y);
    }
    cv::Point2f global(0, 0);
    if (vx.size() >= 3) {
        std::nth_element(vx.begin(), vx.begin() + long(vx.size() / 2), vx.end());
        std::nth_element(vy.begin(), vy.begin() + long(vy.size() / 2), vy.end());
        global = {vx[vx.size() / 2], vy[vy.size() / 2]};
    }
    project(v, cur.pos_pred_mm, pr);  // guidance where nothing better is known
    float speed = 0;
    for (size_t i = 0; i < n; ++i) {
        if (f1[i] && f2[i]) {
            const cv::Point2f d = p1[i] - p2[i];
            pr[i] = p1[i] + d;
            speed = std::max(speed, std::abs(d.x) + std::abs(d.y));
        } else if (f1[i]) {
            pr[i] = p1[i] + global;
        } else {
            // Lost: where its neighbours found in the last frame say it is (a stale projection
            // lags the surface, and the window there may hold another corner).
            cv::Point2f sum(0, 0);
            int cnt = 0;
            for (int k = 0; k < 4; ++k) {
                const int32_t j = topo->neighbours[i][size_t(k)];
                if (j < 0 || !f1[size_t(j)] || !vt.view[size_t(v)].has_nb_offset_px[i][size_t(k)])
                    continue;
                const cv::Point2f vj = f2[size_t(j)] ? p1[size_t(j)] - p2[size_t(j)] : global;
                sum += p1[size_t(j)] + vj + vt.view[size_t(v)].nb_offset_px[i][size_t(k)];
                ++cnt;
            }
            if (cnt > 0)
                pr[i] = sum * (1.f / float(cnt));
        }
    }
    radius = std::clamp(int(std::ceil(float(prm.min_search_radius_px) + 0.25f * speed)),
                        prm.min_search_radius_px, prm.max_search_radius_px);
    // No motion known in this view (the frame after the rest pose, a restore, a view that lost
    // everything): the surface may already move several pixels a frame, so search as far as
    // allowed. window_for keeps the window within half a square where the squares are small.
    // (The rest frame's velocities are zeros: it was found where it was detected.)
    if (vx.size() < 3 || frames == 1)
        radius = prm.max_search_radius_px;
}

// A corner not found where predicted is looked for again: where its found neighbours say it is
// (their last offsets to it), else where pyramidal Lucas-Kanade (paper 5.2) carries it from the
// previous image: large motions, such as the first frame of a take that starts moving.
void Tracker::Impl::retry_view(int v, const cv::Mat& img) {
    const size_t n = topo->vertex_count();
    auto& fx = cur.view[size_t(v)].fix;
    auto ok = [&](size_t i) { return kind_ok(v, i, fx[i]); };
    // Rounds: corners found again in one round tell where to look for their neighbours in the next,
    // so a lost patch (a forearm that swung away) is taken back from its edge inwards.
    for (int round = 0; round < 4; ++round) {
        retry_idx.clear();
        retry_pred.clear();
        for (size_t i = 0; i < n; ++i) {
            if (ok(i))
                continue;
            // A local affine map grid -> image from the found corners within two squares follows
            // the patch's rotation and stretch; one or two found neighbours give their offsets.
            const cv::Point2i uv = topo->grid_uv[i];
            double a[6][7] = {};  // normal equations of the affine fit, augmented
            int cnt = 0;
            for (int dv = -2; dv <= 2; ++dv) {
                for (int du = -2; du <= 2; ++du) {
                    auto it = index_of.find(key(uv + cv::Point2i(du, dv)));
                    if ((du == 0 && dv == 0) || it == index_of.end() || !ok(it->second))
                        continue;
                    const cv::Point2f q = fx[it->second].corner.position_px;
                    const double row[3] = {double(du), double(dv), 1.0};
                    for (int r = 0; r < 3; ++r)
                        for (int c = 0; c < 3; ++c) {
                            a[r][c] += row[r] * row[c];
                            a[r + 3][c + 3] += row[r] * row[c];
                        }
                    for (int r = 0; r < 3; ++r) {
                        a[r][6] += row[r] * q.x;
                        a[r + 3][6] += row[r] * q.y;
                    }
                    ++cnt;
                }
            }
            cv::Point2f guess;
            bool have = false;
            if (cnt >= 3) {
                cv::Matx33d M;
                cv::Vec3d bx, by;
                for (int r = 0; r < 3; ++r) {
                    for (int c = 0; c < 3; ++c)
                        M(r, c) = a[r][c];
                    bx[r] = a[r][6];
                    by[r] = a[r + 3][6];
                }
                cv::Vec3d sx, sy;
                // Collinear neighbours leave M singular: fall through to the offsets.
                if (cv::determinant(M) > 1e-6 && cv::solve(M, bx, sx) && cv::solve(M, by, sy)) {
                    guess = cv::Point2f(float(sx[2]), float(sy[2]));  // the map at (du,dv) = 0
                    have = true;
                }
            }
            if (!have) {
                cv::Point2f sum(0, 0);
                int nk = 0;
                for (int k = 0; k < 4; ++k) {
                    const int32_t j = topo->neighbours[i][size_t(k)];
                    if (j < 0 || !vt.view[size_t(v)].has_nb_offset_px[i][size_t(k)] ||
                        !ok(size_t(j)))
                        continue;
                    sum += fx[size_t(j)].corner.position_px +
                           vt.view[size_t(v)].nb_offset_px[i][size_t(k)];
                    ++nk;
                }
                if (nk > 0)
                    guess = sum * (1.f / float(nk)), have = true;
            }
            if (have) {
                retry_idx.push_back(i);
                retry_pred.push_back(guess);
            }
        }
        // Last resort in the first round, for corners seen in the previous frame whose
        // surroundings are lost too (the first frame of a take that starts moving fast):
        // pyramidal Lucas-Kanade (paper 5.2) carries them from the previous image.
        if (round == 0 && !prev_img[size_t(v)].empty()) {
            lk_in.clear();
            lk_idx.clear();
            queued.assign(n, 0);
            for (size_t i : retry_idx)
                queued[i] = 1;
            for (size_t i = 0; i < n; ++i) {
                if (!ok(i) && !queued[i] && vt.view[size_t(v)].found[i]) {
                    lk_idx.push_back(i);
                    lk_in.push_back(vt.view[size_t(v)].px[i]);
                }
            }
            if (!lk_in.empty()) {
                // At half resolution (21x21 there spans 42 px).
                if (!prev_half_made[size_t(v)]) {
                    cv::resize(prev_img[size_t(v)], prev_half[size_t(v)], cv::Size(), 0.5, 0.5,
                               cv::INTER_AREA);
                    prev_half_made[size_t(v)] = true;
                }
                cv::resize(img, cur_half, prev_half[size_t(v)].size(), 0, 0, cv::INTER_AREA);
                for (auto& p : lk_in)
                    p *= 0.5f;
                // Its point is only where the X-corner search looks next (a window of +-4 px):
                // a tenth of a half-resolution pixel is enough, and 10 steps a level (OpenCV's 30
                // steps to 0.01 px cost 6.5 ms for the 240 corners a card hid at once).
                cv::calcOpticalFlowPyrLK(
                    prev_half[size_t(v)], cur_half, lk_in, lk_out, lk_status, lk_err,
                    cv::Size(21, 21), 2,
                    cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 10, 0.1));
                for (size_t q = 0; q < lk_idx.size(); ++q) {
                    if (!lk_status[q])
                        continue;
                    retry_idx.push_back(lk_idx[q]);
                    retry_pred.push_back(lk_out[q] * 2.f);
                }
            }
        }
        if (retry_pred.empty())
            return;
        each_radius.resize(retry_idx.size());
        each_small.resize(retry_idx.size());
        for (size_t q = 0; q < retry_idx.size(); ++q) {
            const float sp = short_px[size_t(v)][retry_idx[q]];
            each_small[q] = small_squares(sp);
            each_radius[q] = uint8_t(window_for(prm.min_search_radius_px + 1, sp));
        }
        if (!refine_each(img, retry_pred, each_radius, each_small, retry_fix))
            return;
        size_t refound = 0;
        for (size_t q = 0; q < retry_idx.size(); ++q) {
            const size_t i = retry_idx[q];
            if (retry_fix[q].found) {
                fx[i] = retry_fix[q];
                refound += ok(i);
            } else if (!fx[i].found) {
                fx[i].corner.position_px = retry_pred[q];  // guidance for the next frame
            }
        }
        if (refound == 0)
            return;
    }
}

Tracker::Tracker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Tracker::~Tracker() = default;

Result<std::unique_ptr<Tracker>> Tracker::create(const RestModel& rest,
                                                 const StereoCalibration& calib,
                                                 const TrackerParams& prm) {
    if (!rest.topology || rest.topology->vertex_count() == 0)
        return make_error(Errc::invalid_argument, "rest model has no vertices");
    if (auto s = validate_xcorner_params(prm.xcorner); !s)
        return s.error();
    if (prm.min_search_radius_px < 1 || prm.max_search_radius_px < prm.min_search_radius_px)
        return make_error(Errc::invalid_argument, "tracker: search radius range is empty");
    if (!(prm.validity_c > 0))
        return make_error(Errc::invalid_argument, "tracker: validity_c must be positive");
    if (prm.extension_min_response < 0)
        return make_error(Errc::invalid_argument,
                          "tracker: extension_min_response must not be negative");
    if (!(prm.grazing_above_deg >= 0.f && prm.grazing_above_deg <= prm.grazing_below_deg &&
          prm.grazing_below_deg <= 90.f))
        return make_error(Errc::invalid_argument,
                          "tracker: grazing_above_deg and grazing_below_deg must be in 0..90, in "
                          "that order");
    auto m = std::make_unique<Impl>();
    m->calib = calib;
    m->prm = prm;
    for (int v = 0; v < 2; ++v) {
        m->nv[v] = normalized_view(calib, v);
        cv::Rodrigues(cv::Mat(calib.rotation(v)), m->rvec[v]);
        m->tvec[v] = calib.translation_mm(v);
    }
    const cv::Vec3d t = calib.T_mm;
    m->E = cv::Matx33d(0, -t[2], t[1], t[2], 0, -t[0], -t[1], t[0], 0) * calib.R;
    m->f_right = 0.5 * (calib.M2(0, 0) + calib.M2(1, 1));
    m->small_xc = xcorner_params_for_ring_radius(3, prm.xcorner);
    m->faint_xc = prm.xcorner;
    m->faint_xc.min_response = std::min(prm.xcorner.min_response, prm.extension_min_response);
    m->faint_small_xc = xcorner_params_for_ring_radius(3, m->faint_xc);
    // A corner turning away: the squares beyond it curve out of sight within the outer ring, so its
    // boundaries bend (inner and outer rings' crossings up to 22, 22 and 27 degrees from the
    // ring's, opposite crossings up to 22 degrees off a half turn, against 13, 11, 15 and 12), and
    // they turn from the lamp (half the response). Measured on the 24 stress seeds (the note of
    // issue 16): 60-70 deg 92.5 -> 94.9 %, 70-75 deg 58.2 -> 62.6 %.
    m->grazing_xc = m->small_xc;
    m->grazing_xc.max_inner_bend = 4000;
    m->grazing_xc.max_outer_bend = 4000;
    m->grazing_xc.max_inner_outer_bend = 5000;
    m->grazing_xc.max_opposite_error = 4000;
    m->grazing_xc.min_response = m->small_xc.min_response / 2;
    m->faint_grazing_xc = m->grazing_xc;
    m->faint_grazing_xc.min_response =
        std::min(m->grazing_xc.min_response, m->faint_small_xc.min_response);
    if (prm.grazing_above_deg < prm.grazing_below_deg) {
        m->grazing_cos[0] = std::cos(double(prm.grazing_above_deg) * (CV_PI / 180.0));
        m->grazing_cos[1] = std::cos(double(prm.grazing_below_deg) * (CV_PI / 180.0));
    }
    for (int v = 0; v < 2; ++v) {
        const cv::Matx33d R = calib.rotation(v);
        const cv::Vec3d c = -(R.t() * calib.translation_mm(v));
        m->centre_mm[v] = cv::Point3d(c[0], c[1], c[2]);
    }
    m->mu = rest.mu_mm;
    m->sigma = std::max(rest.sigma_mm, prm.elasticity * rest.mu_mm);
    m->topo = rest.topology;
    const size_t n = rest.topology->vertex_count();
    for (size_t i = 0; i < n; ++i) {
        m->known.insert(m->key(rest.topology->grid_uv[i]));
        m->index_of[m->key(rest.topology->grid_uv[i])] = i;
        const cv::Point2f p[2] = {rest.rest_px[0][i], rest.rest_px[1][i]};
        const int8_t polarity[2] = {rest.polarity[0][i], rest.polarity[1][i]};
        const uint16_t angle[2] = {kNoAngle, kNoAngle};
        m->add_vertex(cv::Point3d(rest.rest_pos_mm[i]), p, polarity, angle);
    }
    return std::unique_ptr<Tracker>(new Tracker(std::move(m)));
}

namespace {

// Times the stages of one frame into stage_ns, each from the end of the one before.
class StageTimer {
  public:
    StageTimer(StageClock* clock, std::array<int64_t, kTrackStages>* stage_ns)
        : clock_(clock), stage_ns_(stage_ns), t_prev_(clock ? clock->now_ns() : 0) {
        if (stage_ns_)
            stage_ns_->fill(0);
    }
    void lap(TrackStage s) {
        if (!clock_ || !stage_ns_)
            return;
        const int64_t t = clock_->now_ns();
        (*stage_ns_)[size_t(s)] = t - t_prev_;
        t_prev_ = t;
    }

  private:
    StageClock* clock_;
    std::array<int64_t, kTrackStages>* stage_ns_;
    int64_t t_prev_;
};

}  // namespace

Status Tracker::track(const cv::Mat& left, const cv::Mat& right, uint64_t frame_index,
                      int64_t capture_ns, MeshFrame& out, StageClock* clock,
                      std::array<int64_t, kTrackStages>* stage_ns) {
    Impl& m = *impl_;
    const cv::Mat* img[2] = {&left, &right};
    if (auto s = m.check_images(img, frame_index); !s)
        return s.error();
    StageTimer timer(clock, stage_ns);
    const size_t n = m.topo->vertex_count();  // before the lattice grows this frame

    m.predict();
    if (auto s = m.refine(img, frame_index); !s)
        return s.error();
    timer.lap(TrackStage::refine);
    m.triangulate();
    timer.lap(TrackStage::triangulate);
    m.validate();
    timer.lap(TrackStage::validate);
    m.occlusion();
    timer.lap(TrackStage::occlusion);
    m.update_state();
    if (m.prm.extend_lattice)
        m.extend(img);
    timer.lap(TrackStage::extend);
    m.keep_images(img);
    m.grade_precision(n);
    ++m.frames;
    m.report(frame_index, capture_ns, n, out);
    return {};
}

Status Tracker::Impl::check_images(const cv::Mat* img[2], uint64_t frame_index) const {
    for (int v = 0; v < 2; ++v) {
        if (img[v]->type() != CV_8UC1 || img[v]->size() != calib.image_size) {
            return make_error(Errc::invalid_argument,
                              std::string(v == 0 ? "left" : "right") + " image of frame " +
                                  std::to_string(frame_index) +
                                  " is not 8-bit grey of the calibration's size");
        }
    }
    return {};
}

// 1a. Each corner's 3D prediction: constant velocity where it has a motion, else where it was.
void Tracker::Impl::predict() {
    const size_t n = topo->vertex_count();
    cur.pos_pred_mm.resize(n);
    for (size_t i = 0; i < n; ++i)
        cur.pos_pred_mm[i] = vt.has_motion[i]
                                 ? vt.pos_last_mm[i] + (vt.pos_last_mm[i] - vt.pos_prev_mm[i])
                                 : vt.pos_last_mm[i];
    // An interpolated corner (state 2) has no motion of its own (its noise, extrapolated, runs
    // off), but the body carries it: it moves with the rigid motion of the corners measured in the
    // last two frames. (A one-view estimate keeps its own prediction: its ray holds it, and the
    // rigid motion of a rolling sleeve moved the seam's one-view corners off it.) Without it the
    // estimate lags by a frame's motion, and a corner found again as an occluder uncovers it is
    // looked for where it was (an arm accelerating through 16 px a frame left a whole lattice
    // behind an occluder's edge, stress seed 38).
    auto carried = [&](size_t i) {
        return !vt.has_motion[i] && vt.state_last[i] == 2 && vt.unmeasured[i] <= kEstimateGapFrames;
    };
    bool any = false;
    for (size_t i = 0; i < n && !any; ++i)
        any = carried(i);
    cv::Matx33d R;
    cv::Vec3d t;
    if (any && lattice_motion(R, t)) {
        for (size_t i = 0; i < n; ++i) {
            if (carried(i))
                cur.pos_pred_mm[i] = cv::Point3d(R * cv::Vec3d(vt.pos_last_mm[i]) + t);
        }
    }
    predict_facing();
}

// The rigid motion (x -> R x + t) that best carries the corners measured in the last two frames
// from the frame before to the last one (Kabsch), when at least kMotionMinCorners have a motion.
bool Tracker::Impl::lattice_motion(cv::Matx33d& R, cv::Vec3d& t) const {
    const size_t n = topo->vertex_count();
    cv::Vec3d ca(0, 0, 0), cb(0, 0, 0);
    size_t m = 0;
    for (size_t i = 0; i < n; ++i) {
        if (!vt.has_motion[i])
            continue;
        ca += cv::Vec3d(vt.pos_prev_mm[i]);
        cb += cv::Vec3d(vt.pos_last_mm[i]);
        ++m;
    }
    if (m < kMotionMinCorners)
        return false;
    ca *= 1.0 / double(m);
    cb *= 1.0 / double(m);
    cv::Matx33d H = cv::Matx33d::zeros();
    for (size_t i = 0; i < n; ++i) {
        if (!vt.has_motion[i])
            continue;
        H += (cv::Vec3d(vt.pos_prev_mm[i]) - ca) * (cv::Vec3d(vt.pos_last_mm[i]) - cb).t();
    }
    cv::Matx33d U, Vt;
    cv::Matx31d w;
    cv::SVD::compute(H, w, U, Vt);
    R = Vt.t() * U.t();
    if (cv::determinant(R) < 0) {  // a reflection: flip the least significant axis
        cv::Matx33d D = cv::Matx33d::eye();
        D(2, 2) = -1;
        R = Vt.t() * D * U.t();
    }
    t = cb - R * ca;
    return true;
}

// 1a'. Whether each corner's predicted surface faces each camera: the normal from its grid
//      neighbours' predictions. Up to 96 degrees counts as facing (predictions of hidden corners
//      are rough); a corner without two crossing neighbours counts as facing.
void Tracker::Impl::predict_facing() {
    const MeshTopology& T = *topo;
    const size_t n = T.vertex_count();
    const auto& P = cur.pos_pred_mm;
    auto normal_of = [&](size_t i, cv::Vec3d& nrm) {
        cv::Vec3d d[2];
        for (int a = 0; a < 2; ++a) {
            const int32_t f = T.neighbours[i][size_t(a)], b = T.neighbours[i][size_t(a + 2)];
            if (f < 0 && b < 0)
                return false;
            d[a] = cv::Vec3d((f >= 0 ? P[size_t(f)] : P[i]) - (b >= 0 ? P[size_t(b)] : P[i]));
        }
        nrm = d[0].cross(d[1]);
        return cv::norm(nrm) > 0;
    };
    if (normal_sign == 0) {
        // At rest the lattice faces the cameras (it was seen in both views).
        double votes = 0;
        for (size_t i = 0; i < n; ++i) {
            cv::Vec3d nrm;
            if (normal_of(i, nrm))
                votes += nrm.dot(cv::Vec3d(centre_mm[0] - P[i])) > 0 ? 1 : -1;
        }
        normal_sign = votes >= 0 ? 1 : -1;
    }
    constexpr double kFacingCos = -0.1;  // 96 degrees
    facing[0].assign(n, 1);
    facing[1].assign(n, 1);
    grazing[0].assign(n, 0);
    grazing[1].assign(n, 0);
    oblique[0].assign(n, 0);
    oblique[1].assign(n, 0);
    const double oblique_cos[2] = {std::cos(kAffineAboveDeg * (CV_PI / 180.0)),
                                   std::cos(kAffineBelowDeg * (CV_PI / 180.0))};
    const bool grazing_on = prm.grazing_above_deg < prm.grazing_below_deg;
    const double grazing_cos[2] = {std::cos(double(prm.grazing_above_deg) * (CV_PI / 180.0)),
                                   std::cos(double(prm.grazing_below_deg) * (CV_PI / 180.0))};
    for (size_t i = 0; i < n; ++i) {
        cv::Vec3d nrm;
        if (!normal_of(i, nrm))
            continue;
        const double len_n = cv::norm(nrm);
        for (int v = 0; v < 2; ++v) {
            const cv::Vec3d to_cam(centre_mm[v] - P[i]);
            const double dot = double(normal_sign) * nrm.dot(to_cam);
            const double len_c = cv::norm(to_cam);
            facing[size_t(v)][i] = dot >= kFacingCos * len_n * len_c;
            const double norms = len_n * len_c;
            const bool turning_away = dot < grazing_cos[0] * norms && dot > grazing_cos[1] * norms;
            grazing[size_t(v)][i] =
                grazing_on && turning_away && vt.view[size_t(v)].found[i] ? kGrazing : uint8_t{0};
            oblique[size_t(v)][i] =
                prm.affine_search && dot < oblique_cos[0] * norms && dot > oblique_cos[1] * norms;
        }
    }
}

// 1b. Predict each corner in each view and find it again on its X-corner.
Status Tracker::Impl::refine(const cv::Mat* img[2], uint64_t frame_index) {
    loose.assign(topo->vertex_count(), 0);
    for (int v = 0; v < 2; ++v) {
        int radius = prm.min_search_radius_px;
        predict_view(v, radius);
        // Corners whose squares are foreshortened (turning away, grazing): the small ring, in a
        // window within half a square; with the grazing checks where a tracked corner turns away.
        const size_t n = topo->vertex_count();
        auto& sp = short_px[size_t(v)];
        sp.resize(n);
        each_radius.resize(n);
        each_small.resize(n);
        for (size_t i = 0; i < n; ++i) {
            sp[i] = shortest_edge_px(v, i);
            each_small[i] = small_squares(sp[i]) ? uint8_t(kSmallRing | grazing[size_t(v)][i]) : 0;
            each_radius[i] = uint8_t(window_for(radius, sp[i]));
        }
        if (auto s = refine_each(*img[v], cur.view[size_t(v)].pred_px, each_radius, each_small,
                                 cur.view[size_t(v)].fix);
            !s)
            return s.error();
        if (auto s = small_ring_fallback(
                *img[v], cur.view[size_t(v)].pred_px, radius, cur.view[size_t(v)].fix,
                [&](size_t i) { return sp[i]; }, 0, &grazing[size_t(v)]);
            !s)
            return s.error();
        if (prm.affine_search)
            if (auto s = affine_fallback(v, *img[v]); !s)
                return s.error();
        retry_view(v, *img[v]);
        if (prm.fault_injection)
            prm.fault_injection(frame_index, v, cur.view[size_t(v)].fix);
    }
    return {};
}

// 2. Triangulate the corners found in both views (right polarity, epipolar consistent).
void Tracker::Impl::triangulate() {
    const MeshTopology& T = *topo;
    const size_t n = T.vertex_count();
    cur.triangulated.assign(n, 0);
    cur.pos_tri_mm.resize(n);
    for (int v = 0; v < 2; ++v) {
        VertexTrack::View& w = vt.view[size_t(v)];
        VertexFrame::View& c = cur.view[size_t(v)];
        c.normalized.resize(n);
        for (size_t i = 0; i < n; ++i) {
            const XCornerFix& f = c.fix[i];
            const bool ok = kind_ok(v, i, f);
            if (ok)
                w.bright_angle[i] = f.corner.bright_angle;
            w.found_prev[i] = w.found[i];
            w.px_prev[i] = w.px[i];
            w.found[i] = ok;
            w.px[i] = ok ? f.corner.position_px : c.pred_px[i];
        }
        for (size_t i = 0; i < n; ++i) {
            if (!w.found[i])
                continue;
            for (int k = 0; k < 4; ++k) {
                const int32_t j = T.neighbours[i][size_t(k)];
                if (j < 0 || !w.found[size_t(j)])
                    continue;
                w.nb_offset_px[i][size_t(k)] = w.px[i] - w.px[size_t(j)];
                w.has_nb_offset_px[i][size_t(k)] = 1;
            }
        }
    }
    // Undistorted only where found in both views (the only corners triangulated; the lens model's
    // iterations cost as much as the triangulation); NaN elsewhere.
    both_idx.clear();
    for (size_t i = 0; i < n; ++i) {
        if (vt.view[0].found[i] && vt.view[1].found[i])
            both_idx.push_back(i);
    }
    for (int v = 0; v < 2; ++v) {
        both_px.resize(both_idx.size());
        for (size_t q = 0; q < both_idx.size(); ++q)
            both_px[q] = cv::Point2d(vt.view[size_t(v)].px[both_idx[q]]);
        normalize_points(calib, v, both_px);
        auto& out = cur.view[size_t(v)].normalized;
        std::fill(out.begin(), out.end(),
                  cv::Point2d(std::numeric_limits<double>::quiet_NaN(),
                              std::numeric_limits<double>::quiet_NaN()));
        for (size_t q = 0; q < both_idx.size(); ++q)
            out[both_idx[q]] = both_px[q];
    }
    for (size_t i : both_idx) {
        if (epipolar_px(cur.view[0].normalized[i], cur.view[1].normalized[i]) > prm.max_epipolar_px)
            continue;
        const cv::Point2d x[2] = {cur.view[0].normalized[i], cur.view[1].normalized[i]};
        cv::Point3d X;
        if (triangulate_dlt(nv, x, 2, X))
            cur.pos_tri_mm[i] = X, cur.triangulated[i] = 1;
    }
}

// 3. Validity criterion (paper 6.2) on every edge between triangulated corners; a corner fails
//    when at least half of its edges fail (its neighbours, with one bad edge each, survive).
void Tracker::Impl::validate() {
    const MeshTopology& T = *topo;
    const size_t n = T.vertex_count();
    cur.valid.assign(n, 0);
    // Anchored: tracked in state 0 last frame and found again near its own prediction.
    anchored.assign(n, 0);
    far_only.assign(n, 0);
    for (size_t i = 0; i < n; ++i)
        anchored[i] = cur.triangulated[i] && vt.state_last[i] == 0 && vt.has_motion[i] &&
                      dist(cur.pos_tri_mm[i], cur.pos_pred_mm[i]) < 0.5 * mu;
    const double band2 = 2.0 * prm.validity_c * sigma;  // stretch_fails below
    for (size_t i = 0; i < n; ++i) {
        if (!cur.triangulated[i])
            continue;
        int edges = 0, fails = 0;
        // Failed edges whose only fault is their length, within twice the band (stretched
        // fabric whose parallel edges are hidden too): agrees_estimate below may pass them.
        int stretch_fails = 0;
        for (int k = 0; k < 4; ++k) {
            const int32_t j = T.neighbours[i][size_t(k)];
            if (j < 0 || !cur.triangulated[size_t(j)])
                continue;
            // The +u/+v edge of i, or the +u/+v edge of j pointing back at i; only a recent length
            // says how much an edge may change.
            const size_t a = k < 2 ? i : size_t(j), e = size_t(k < 2 ? k : k - 2);
            const float last = frames - vt.edge_len_frame[a][e] <= 2 ? vt.edge_len_mm[a][e] : 0.f;
            ++edges;
            const double d = dist(cur.pos_tri_mm[i], cur.pos_tri_mm[size_t(j)]);
            // A failed edge from an anchored corner to one that is not counts against the latter
            // only: the anchored one was measured last frame and is found again within half a
            // square of where its own motion put it (a slip to another corner lands a square
            // off), and a corner that just joined on stretched fabric must not take it down.
            if (!edge_ok(d, last) && (last > 0.f || !stretched_edge_ok(d, parallel_len(i, k)))) {
                const bool counted = !(anchored[i] && !anchored[size_t(j)]);
                fails += counted;
                stretch_fails += counted && last <= 0.f && d >= mu - band2 && d <= mu + band2;
            }
        }
        // A corner none of whose neighbours could be checked keeps to its own motion.
        // And with a motion history, the corner must be near its prediction: a tracker that jumped
        // to another corner next to its only checked neighbour keeps that edge's length, not its
        // own path.
        const double jump = dist(cur.pos_tri_mm[i], cur.pos_pred_mm[i]);
        // Without a motion history (just found again), its offsets to its neighbours must be the
        // ones it had: the local fabric turns slowly; a corner one diagonal off turns them by 90
        // deg.
        // An estimated corner (state 1 or 2 last frame) found again must be near its estimate,
        // which moved with the surface while it was hidden.
        const bool followed = vt.has_motion[i] || vt.state_last[i] == 1 || vt.state_last[i] == 2;
        if (!followed && edges > 0) {
            for (int k = 0; k < 4; ++k) {
                const int32_t j = T.neighbours[i][size_t(k)];
                if (j < 0 || !cur.triangulated[size_t(j)] || !vt.has_nb_offset_mm[i][size_t(k)])
                    continue;
                const cv::Point3d off = cur.pos_tri_mm[i] - cur.pos_tri_mm[size_t(j)];
                if (cv::norm(off - cv::Point3d(vt.nb_offset_mm[i][size_t(k)])) > 0.5 * mu)
                    ++fails;
            }
        }
        // A corner found again after it was estimated or lost continues the lattice's lines: the
        // fabric is smooth, so its edge to a neighbour turns little from the neighbour's next
        // edge on the same line (a tracker on the occluder's outline does not).
        int lines = 0;  // lines checked through it (a pair of opposite edges counts as one)
        if (edges > 0) {
            for (int k = 0; k < 2; ++k) {
                const int32_t a = T.neighbours[i][size_t(k)], b = T.neighbours[i][size_t(k + 2)];
                lines +=
                    a >= 0 && b >= 0 && cur.triangulated[size_t(a)] && cur.triangulated[size_t(b)];
            }
        }
        if (vt.state_last[i] != 0 && edges > 0) {
            for (int k = 0; k < 4; ++k) {
                const int32_t j = T.neighbours[i][size_t(k)];
                if (j < 0 || !cur.triangulated[size_t(j)])
                    continue;
                const int32_t jj = T.neighbours[size_t(j)][size_t(k)];
                if (jj < 0 || !cur.triangulated[size_t(jj)])
                    continue;
                ++lines;
                const cv::Point3d a = cur.pos_tri_mm[size_t(j)] - cur.pos_tri_mm[i];
                const cv::Point3d b = cur.pos_tri_mm[size_t(jj)] - cur.pos_tri_mm[size_t(j)];
                const double na = cv::norm(a), nb = cv::norm(b);
                if (na <= 0 || nb <= 0 || a.dot(b) < std::cos(0.25 * CV_PI) * na * nb)
                    ++fails;
            }
        }
        // An estimate (state 1 or 2) can be far off (a one-view estimate at the lattice's border
        // by a square): a corner found again is also right where three anchored neighbours, two
        // of them across it on one line, pass every edge test (a corner one square off fails
        // one of their edges, the diagonal one the line's continuation).
        int anchors = 0;
        for (int k = 0; k < 4; ++k) {
            const int32_t j = T.neighbours[i][size_t(k)];
            anchors += j >= 0 && anchored[size_t(j)];
        }
        const bool pinned = fails == 0 && anchors >= 3;
        // Estimated on its ray in one view last frame, and found again near the estimate's
        // projection in both views, within a fraction of a square in the image: the estimate's
        // depth can be off by more than the 3D tests allow (a patch seen in one view only), but
        // a corner of the same kind is a square or more away in each image.
        auto near_prediction_px = [&] {
            for (int v = 0; v < 2; ++v) {
                const float sq = short_px[size_t(v)][i];
                if (!(std::isfinite(sq) &&
                      cv::norm(vt.view[size_t(v)].px[i] - cur.view[size_t(v)].pred_px[i]) <=
                          kRefindImageFraction * sq))
                    return false;
            }
            return true;
        };
        const bool near_px = vt.state_last[i] == 1 && vt.unmeasured[i] == 0 && near_prediction_px();
        // A corner with no neighbour to check it by that was interpolated for a frame or two, or
        // estimated on its ray in one view (its squares or the neighbours' cut by an occluder's
        // edge), and is found again close to the estimate, which drifted for only that long: a
        // corner of the same kind one square off lies a whole square away.
        // (Or measured last frame, just found again there: no motion yet.)
        const bool brief =
            (vt.state_last[i] <= 2 && vt.unmeasured[i] <= kBriefGapFrames && jump < 0.3 * mu) ||
            near_px;
        // Estimated (one view, or interpolated from the lattice) and found again in both views
        // where the estimate is: within a quarter of a square in 3D and within kRefindImageFraction
        // of its shortest edge in each image. A corner of the same kind is a diagonal away, so
        // only an estimate off by more than a square could be found so (the occluder or the turn
        // hid it for longer than a brief gap: the estimate followed its lattice meanwhile).
        const bool agrees_estimate = (vt.state_last[i] == 1 || vt.state_last[i] == 2) &&
                                     vt.unmeasured[i] <= kEstimateGapFrames && jump < 0.25 * mu &&
                                     near_prediction_px();
        // Such a corner may also be checked only by edges that are too long for the band and
        // have no recent length of their own nor a parallel one (the stretch of a flexing elbow
        // under an occluder), when an anchored neighbour holds it.
        const bool stretched_back =
            agrees_estimate && anchors >= 1 && fails > 0 && fails == stretch_fails;
        cur.valid[i] = edges > 0 ? ((2 * fails < edges || stretched_back) &&
                                    (!followed || jump < 0.5 * mu || pinned || near_px))
                                 : ((vt.has_motion[i] && jump < prm.max_edge_change_mm) || brief ||
                                    agrees_estimate);
        // (Two perpendicular edges alone pass a corner one diagonal off: a line through it too.)
        far_only[i] = !cur.valid[i] && fails == 0 && edges >= 2 && lines > 0;
        // A corner lost for longer than a brief gap has no estimate that moved with the surface,
        // only where it was lost. With no anchored neighbour, nothing ties it to its identity: an
        // occluder that had hidden the whole lattice for 8 frames while the arm moved two squares
        // left it to come back two squares over, consistent in every edge, line and offset, and
        // near its last positions. It comes back from the lattice: beside an anchored corner, or
        // found again by the extension.
        if (vt.state_last[i] == 3 && vt.unmeasured[i] > kBriefGapFrames && anchors == 0)
            cur.valid[i] = 0, far_only[i] = 0;
    }
    // A row found again together after an estimate that drifted by half a square (hidden for
    // long in one view): far from its estimate, but every edge and line passes, two edges at
    // least and a line, and one of them to a corner valid on its own (a row off by a square would
    // break that edge).
    for (size_t i = 0; i < n; ++i) {
        if (!far_only[i])
            continue;
        for (int k = 0; k < 4 && !cur.valid[i]; ++k) {
            const int32_t j = T.neighbours[i][size_t(k)];
            if (j >= 0 && cur.valid[size_t(j)] && !far_only[size_t(j)])
                cur.valid[i] = 1;
        }
    }
}

// 4. Occlusions: corners that failed are estimated from one view or interpolated (paper 6.3,
//    6.4); the estimates guide the search in the next frame (6.5).
void Tracker::Impl::occlusion() {
    const MeshTopology& T = *topo;
    const size_t n = T.vertex_count();
    cur.state.assign(n, 3);
    cur.pos_mm.resize(n);
    for (size_t i = 0; i < n; ++i) {
        if (cur.valid[i])
            cur.state[i] = 0, cur.pos_mm[i] = cur.pos_tri_mm[i];
    }
    newton_iterations = 0;
    if (!prm.estimate_occluded || frames == 0)
        return;
    estimate_occluded(T, n);
    // Tracking guidance (6.5): where an estimated corner was not found, its image position is
    // the estimate's projection, so the search resumes where the corner will reappear.
    // A view that found an estimated corner far from where the estimate projects has followed
    // another corner (a slip by a diagonal keeps the X-corner's kind, and the view's own
    // neighbours agree with it): its track is dropped and guided back too, else the pair would
    // fail the epipolar test for as long as that view keeps the wrong corner.
    for (int v = 0; v < 2; ++v) {
        auto& w = vt.view[size_t(v)];
        guide_pts.clear();
        guide_idx.clear();
        for (size_t i = 0; i < n; ++i) {
            if (cur.state[i] == 1 || cur.state[i] == 2)
                guide_pts.push_back(cur.pos_mm[i]), guide_idx.push_back(i);
        }
        project(v, guide_pts, guide_at);
        for (size_t q = 0; q < guide_idx.size(); ++q) {
            const size_t i = guide_idx[q];
            if (w.found[i]) {
                const float sq = short_px[size_t(v)][i];
                const float tol = std::isfinite(sq) ? 0.5f * sq : 8.f;
                if (cv::norm(w.px[i] - guide_at[q]) <= tol)
                    continue;
                w.found[i] = 0;
            }
            w.px[i] = guide_at[q];
        }
    }
}

// 5. Update the state. A lost corner keeps its last position and has no motion; an estimated
//    one moves with its estimate (its prediction for the next frame).
void Tracker::Impl::update_state() {
    const MeshTopology& T = *topo;
    const size_t n = T.vertex_count();
    for (size_t i = 0; i < n; ++i) {
        if (cur.state[i] <= 2) {
            vt.pos_prev_mm[i] = vt.pos_last_mm[i];
            // Motion only from two measured positions: an estimate's noise, extrapolated, runs off.
            vt.has_motion[i] = cur.state[i] == 0 && vt.state_last[i] == 0;
            vt.pos_last_mm[i] = cur.pos_mm[i];
        } else {
            vt.has_motion[i] = 0;
        }
        vt.state_last[i] = cur.state[i];
        uint16_t& gap = vt.unmeasured[i];
        gap = cur.state[i] <= 1 ? 0 : gap == VertexTrack::kLongGap ? gap : uint16_t(gap + 1);
    }
    for (size_t i = 0; i < n; ++i) {
        if (!cur.valid[i])
            continue;
        for (int k = 0; k < 2; ++k) {
            const int32_t j = T.neighbours[i][size_t(k)];
            if (j >= 0 && cur.valid[size_t(j)]) {
                vt.edge_len_mm[i][size_t(k)] =
                    float(dist(vt.pos_last_mm[i], vt.pos_last_mm[size_t(j)]));
                vt.edge_len_frame[i][size_t(k)] = frames;
            }
        }
    }
    for (size_t i = 0; i < n; ++i) {
        if (!cur.valid[i])
            continue;
        for (int k = 0; k < 4; ++k) {
            const int32_t j = T.neighbours[i][size_t(k)];
            if (j < 0 || !cur.valid[size_t(j)])
                continue;
            vt.nb_offset_mm[i][size_t(k)] =
                cv::Point3f(vt.pos_last_mm[i] - vt.pos_last_mm[size_t(j)]);
            vt.has_nb_offset_mm[i][size_t(k)] = 1;
        }
    }
}

// The optical-flow fallback needs the previous images. It only has to bring a corner within
// the X-corner search window, so it runs at half resolution; the halves are made when it runs
// (retry_view), and a copy costs less than halving both images every frame (buffers reused: no
// allocation).
void Tracker::Impl::keep_images(const cv::Mat* img[2]) {
    for (int v = 0; v < 2; ++v) {
        img[v]->copyTo(prev_img[size_t(v)]);  // the caller's buffer may be reused
        prev_half_made[size_t(v)] = false;
    }
}

// Precision (issue 16, item 4): which corners triangulated in both views are not precise enough
// for state 0. A triangulated point's error follows from how well each image locates its corner:
// a ray's error at the point is r = distance x sigma_px / f, and two rays meeting at an angle
// gamma put the point within about sqrt((r_l^2 + r_r^2)/4 (1/sin^2(gamma/2) + 1/cos^2(gamma/2))
// + r_l^2 r_r^2 / (r_l^2 + r_r^2)) (depth, across, out of the epipolar plane). An image locates a
// corner worse as its squares turn away: sigma_px = sigma_face_on / cos(angle)^kAngleExponent, the
// angle between the surface normal (from the grid neighbours) and the line of sight. The face-on
// figure is learnt from the take itself, not assumed: the residuals of the corners triangulated
// facing both cameras within 45 degrees from their epipolar lines, whose variance is the sum of
// the two views' (median-based, so that a few bad fixes do not move it; smoothed over frames).
// It takes in noise, blur, contrast, square size and calibration error alike.
void Tracker::Impl::grade_precision(size_t n) {
    const MeshTopology& T = *topo;
    const size_t nn = T.vertex_count();
    reduced.assign(nn, 0);
    if (!(prm.state0_max_error_mm > 0))
        return;
    // Measured on stress seeds 1-10 (state-0 RMSE by viewing angle against truth, relative to
    // 0-30 deg: 1.3 at 30-45, 1.9 at 45-55, 2.6 at 55-60, 3.4 at 60-65, 4.6 at 65-70, 5.6 at
    // 70-75 deg, about 1 / cos^1.6).
    constexpr double kAngleExponent = 1.6;
    constexpr double kFaceOnCos = 0.70710678;  // 45 degrees
    constexpr double kMinCos = 0.08715574;     // 85 degrees: the model's limit
    const auto measured = [&](size_t j) {
        return j >= n || cur.state[j] <= 1;  // joined this frame, or measured
    };
    const auto& P = vt.pos_last_mm;
    const auto step = [&](size_t i, int k) {  // the measured neighbour of i along k, or -1
        const int32_t j = T.neighbours[i][size_t(k)];
        return j >= 0 && measured(size_t(j)) ? j : -1;
    };
    // Per vertex, the cosines of its viewing angles in the two views; false without a normal.
    // The tangents are central differences; at the lattice's border, where the squares turn away,
    // a second-order one-sided difference (3 P_i - 4 P_1 + P_2) / 2: the chord to the one
    // neighbour would be the tangent half a square back, up to 10 degrees off on a forearm.
    const auto cosines = [&](size_t i, double c[2]) {
        cv::Vec3d d[2];
        for (int a = 0; a < 2; ++a) {
            const int32_t f = step(i, a), b = step(i, a + 2);
            if (f >= 0 && b >= 0) {
                d[a] = cv::Vec3d(P[size_t(f)] - P[size_t(b)]);
                continue;
            }
            const int32_t one = f >= 0 ? f : b;
            if (one < 0)
                return false;
            const int32_t two = step(size_t(one), f >= 0 ? a : a + 2);
            const cv::Vec3d t = two >= 0 ? cv::Vec3d(P[size_t(one)] * 4 - P[size_t(two)] - P[i] * 3)
                                         : cv::Vec3d(P[size_t(one)] - P[i]);
            d[a] = f >= 0 ? t : -t;
        }
        const cv::Vec3d nrm = d[0].cross(d[1]);
        const double len_n = cv::norm(nrm);
        if (!(len_n > 0))
            return false;
        for (int v = 0; v < 2; ++v) {
            const cv::Vec3d to_cam(centre_mm[v] - P[i]);
            c[v] = std::max(kMinCos, std::abs(nrm.dot(to_cam)) / (len_n * cv::norm(to_cam)));
        }
        return true;
    };
    const auto growth = [&](double c) { return std::pow(c, -kAngleExponent); };
    // Once per vertex graded or sampled: how much worse each view locates it than face-on, and
    // whether both views see it within 45 degrees (growth: NaN without a normal).
    grade_growth.resize(nn);
    grade_face_on.assign(nn, 0);
    grade_epi_px.assign(n, 0.0);
    for (size_t i = 0; i < nn; ++i) {
        auto& g = grade_growth[i];
        double c[2];
        if ((i < n && cur.state[i] != 0) || !cosines(i, c)) {
            g = {std::nan(""), std::nan("")};
            continue;
        }
        g = {growth(c[0]), growth(c[1])};
        grade_face_on[i] = std::min(c[0], c[1]) >= kFaceOnCos;
        if (i < n && cur.triangulated[i])
            grade_epi_px[i] = epipolar_px(cur.view[0].normalized[i], cur.view[1].normalized[i]);
    }
    // The face-on precision: of each such corner's residual e, e^2 / (g_l^2 + g_r^2) estimates
    // sigma_face_on^2 (one component of each view's error); its median is 0.455 of the mean (chi
    // square, one degree of freedom).
    grade_samples.clear();
    for (size_t i = 0; i < n; ++i) {
        if (cur.state[i] != 0 || !cur.triangulated[i] || !grade_face_on[i])
            continue;
        const auto& g = grade_growth[i];
        const double e = grade_epi_px[i];
        grade_samples.push_back(e * e / (g[0] * g[0] + g[1] * g[1]));
    }
    constexpr size_t kMinSamples = 16;
    if (grade_samples.size() >= kMinSamples) {
        auto mid = grade_samples.begin() + ptrdiff_t(grade_samples.size() / 2);
        std::nth_element(grade_samples.begin(), mid, grade_samples.end());
        const double est = std::sqrt(*mid / 0.455);
        // Over about 10 frames: one frame's 16 residuals scatter by a fifth.
        sigma_px_face_on = sigma_px_face_on < 0 ? est : 0.9 * sigma_px_face_on + 0.1 * est;
    }
    if (sigma_px_face_on < 0) {
        reduced = loose;  // nothing learnt yet: only the grazing checks' fixes
        return;
    }
    const double f[2] = {0.5 * (calib.M1(0, 0) + calib.M1(1, 1)),
                         0.5 * (calib.M2(0, 0) + calib.M2(1, 1))};
    const double max2 = prm.state0_max_error_mm * prm.state0_max_error_mm;
    for (size_t i = 0; i < nn; ++i) {
        if (i < n && cur.state[i] != 0)
            continue;
        // Without two crossing measured neighbours (a corner at a tip of the lattice, most of them
        // joined this frame at its border), neither its viewing angle nor its edges vouch for it:
        // on stress seed 3, 0.7-1.8 mm off at 63-71 degrees.
        const auto& g = grade_growth[i];
        if (std::isnan(g[0])) {
            reduced[i] = 1;
            continue;
        }
        const cv::Vec3d ray[2] = {cv::Vec3d(P[i] - centre_mm[0]), cv::Vec3d(P[i] - centre_mm[1])};
        const double dist[2] = {cv::norm(ray[0]), cv::norm(ray[1])};
        double r2[2];
        for (int v = 0; v < 2; ++v) {
            const double r = dist[v] * sigma_px_face_on * g[size_t(v)] / f[v];
            r2[v] = r * r;
        }
        const double cos_gamma = std::clamp(ray[0].dot(ray[1]) / (dist[0] * dist[1]), -1.0, 1.0);
        const double s2 = std::max(1e-12, 0.5 * (1 - cos_gamma));  // sin^2(gamma/2)
        const double c2 = std::max(1e-12, 0.5 * (1 + cos_gamma));  // cos^2(gamma/2)
        const double e2 =
            0.25 * (r2[0] + r2[1]) * (1 / s2 + 1 / c2) + r2[0] * r2[1] / (r2[0] + r2[1]);
        reduced[i] = e2 > max2;
        // A fix off by more than its precision is off along the epipolar line too, half the time:
        // a residual above 3 sigma of what the two views' precision there gives is not state 0.
        if (i < n && !reduced[i]) {
            const double e = grade_epi_px[i];
            reduced[i] =
                e * e > 9 * sigma_px_face_on * sigma_px_face_on * (g[0] * g[0] + g[1] * g[1]);
        }
        reduced[i] |= loose[i];
    }
}

// The frame's mesh: n vertices were tracked; those beyond joined this frame (just validated).
void Tracker::Impl::report(uint64_t frame_index, int64_t capture_ns, size_t n,
                           MeshFrame& out) const {
    const size_t nn = topo->vertex_count();
    out.frame_index = frame_index;
    out.capture_ns = capture_ns;
    out.topology = topo;
    out.pos_mm.resize(nn);
    out.state.resize(nn);
    for (size_t i = 0; i < nn; ++i) {
        out.pos_mm[i] = cv::Point3f(vt.pos_last_mm[i]);
        out.state[i] = i < n ? VertexState(cur.state[i]) : VertexState::triangulated;
        if (out.state[i] == VertexState::triangulated && i < reduced.size() && reduced[i])
            out.state[i] = VertexState::one_view;
    }
    out.update_report();
    out.report.newton_iterations = newton_iterations;
}

// One view (paper 6.3): a corner that failed but was found in a view lies on that view's ray; its
// depth, jointly with the other such corners it shares edges with, keeps its edges at their
// lengths of the last frame (triangle pose estimation, Newton) and, beyond the paper, its grid
// lines' second differences (OneViewBend: the lengths alone leave the depth of a patch facing the
// camera free, which on a 240-frame take left one-view errors of 10 mm). Found in both views but
// failed, the view is chosen by the criterion: each view's estimate from the valid neighbours
// alone, the one whose edges fit. Then (6.4) corners hidden in both views, or whose estimate
// failed, are interpolated from the lattice around them; a corner with no known corner around stays
// lost.
void Tracker::Impl::estimate_occluded(const MeshTopology& T, size_t n) {
    // Edge lengths of the last frame need both ends known then, and within twice the band (the
    // stretch edge_ok allows): a corner hidden for long beside one found again, across a closed
    // sleeve's seam, is many squares from it in their last positions.
    const double len_band = 2.0 * prm.validity_c * sigma;
    auto last_len_ok = [&](size_t i, size_t j) {
        if (vt.state_last[i] > 2 || vt.state_last[j] > 2)
            return false;
        const double d = dist(vt.pos_last_mm[i], vt.pos_last_mm[j]);
        return d >= mu - len_band && d <= mu + len_band;
    };
    ov_view.assign(n, -1);
    cand.clear();
    for (size_t i = 0; i < n; ++i) {
        if (cur.state[i] == 0 || vt.state_last[i] > 2)
            continue;
        const bool f0 = vt.view[0].found[i] != 0, f1 = vt.view[1].found[i] != 0;
        if (f0 != f1) {
            ov_view[i] = f0 ? 0 : 1;
        } else if (f0 && f1) {
            // Both: each view's estimate from the valid neighbours; the better fit wins.
            double best = 1e30;
            for (int v = 0; v < 2; ++v) {
                auto ray = ray_of(calib, v, vt.view[size_t(v)].px[i]);
                if (!ray)
                    continue;
                OneViewProblem pb;
                pb.unknowns.push_back({*ray, std::max(1.0, depth_along(*ray, vt.pos_last_mm[i]))});
                for (int k = 0; k < 4; ++k) {
                    const int32_t j = T.neighbours[i][size_t(k)];
                    if (j < 0 || cur.state[size_t(j)] != 0 || !last_len_ok(i, size_t(j)))
                        continue;
                    pb.fixed_mm.push_back(cur.pos_mm[size_t(j)]);
                    pb.edges.push_back({0, int(pb.fixed_mm.size() - 1), true,
                                        dist(vt.pos_last_mm[i], vt.pos_last_mm[size_t(j)])});
                }
                auto sol = solve_one_view(pb, prm.one_view);
                if (!sol || !sol->converged)
                    continue;
                newton_iterations = std::max(newton_iterations, sol->iterations);
                if (sol->max_residual_mm < best)
                    best = sol->max_residual_mm, ov_view[i] = int8_t(v);
            }
        }
        if (ov_view[i] >= 0)
            cand.push_back(i);
    }
    // Unknowns need two edges (to valid corners or to other unknowns); drop the rest until stable.
    unknown_of.assign(n, -1);
    ov_first = ov_view;
    bool changed = true;
    while (changed) {
        changed = false;
        for (size_t i : cand) {
            if (ov_view[i] < 0)
                continue;
            int edges = 0;
            for (int k = 0; k < 4; ++k) {
                const int32_t j = T.neighbours[i][size_t(k)];
                if (j >= 0 && (cur.state[size_t(j)] == 0 || ov_view[size_t(j)] >= 0) &&
                    last_len_ok(i, size_t(j)))
                    ++edges;
            }
            if (edges < 2)
                ov_view[i] = -1, changed = true;
        }
    }
    // A corner left with one edge, to a valid corner whose grid line goes on through another
    // valid one: the bend of those three (added below) pins its depth. It is solved on its own
    // (pinned): joined to other unknowns, a row of such corners could slide along its rays
    // together, every edge kept (seen 10 mm off at 80 degrees).
    pinned.assign(n, 0);
    auto line_goes_on = [&](size_t i, int k) {
        const int32_t j = T.neighbours[i][size_t(k)];
        if (j < 0 || cur.state[size_t(j)] != 0 || vt.state_last[size_t(j)] > 2)
            return false;
        const int32_t j2 = T.neighbours[size_t(j)][size_t(k)];
        return j2 >= 0 && cur.state[size_t(j2)] == 0 && vt.state_last[size_t(j2)] <= 2;
    };
    if (prm.one_view_bend_weight > 0) {
        for (size_t i : cand) {
            if (ov_view[i] >= 0 || ov_first[i] < 0)
                continue;
            int edges = 0, last = -1;
            for (int k = 0; k < 4; ++k) {
                const int32_t j = T.neighbours[i][size_t(k)];
                if (j >= 0 && (cur.state[size_t(j)] == 0 || ov_view[size_t(j)] >= 0) &&
                    last_len_ok(i, size_t(j)))
                    ++edges, last = k;
            }
            // (Measured last frame: its line's last bend, the test below, is then a measurement.)
            if (edges == 1 && vt.state_last[i] <= 1 &&
                cur.state[size_t(T.neighbours[i][size_t(last)])] == 0 && line_goes_on(i, last))
                ov_view[i] = ov_first[i], pinned[i] = 1;
        }
    }
    // Such a corner meets its one edge's length wherever its ray passes near; only the bend says
    // whether its image point is right. Kept where it continues its grid line as the line curved
    // last frame, within what an edge may change in a frame.
    auto continues_line = [&](size_t i, const cv::Point3d& x) {
        for (int k = 0; k < 4; ++k) {
            if (!line_goes_on(i, k))
                continue;
            const size_t j = size_t(T.neighbours[i][size_t(k)]);
            const size_t j2 = size_t(T.neighbours[j][size_t(k)]);
            const cv::Point3d bend_last =
                vt.pos_last_mm[i] - 2.0 * vt.pos_last_mm[j] + vt.pos_last_mm[j2];
            if (dist(x - 2.0 * cur.pos_mm[j] + cur.pos_mm[j2], bend_last) <= prm.max_edge_change_mm)
                return true;
        }
        return false;
    };
    // Connected groups of unknowns, each one problem.
    comp.assign(n, -1);
    int ncomp = 0;
    for (size_t s0 : cand) {
        if (ov_view[s0] < 0 || comp[s0] >= 0)
            continue;
        members.clear();
        stack.assign(1, s0);
        comp[s0] = ncomp;
        while (!stack.empty()) {
            const size_t i = stack.back();
            stack.pop_back();
            members.push_back(i);
            for (int k = 0; k < 4; ++k) {
                const int32_t j = T.neighbours[i][size_t(k)];
                if (j >= 0 && ov_view[size_t(j)] >= 0 && comp[size_t(j)] < 0 && !pinned[i] &&
                    !pinned[size_t(j)] && last_len_ok(i, size_t(j))) {
                    comp[size_t(j)] = ncomp;
                    stack.push_back(size_t(j));
                }
            }
        }
        ++ncomp;
        OneViewProblem pb;
        bool ok = true;
        for (size_t q = 0; q < members.size() && ok; ++q) {
            const size_t i = members[q];
            unknown_of[i] = int(q);
            auto ray = ray_of(calib, ov_view[i], vt.view[size_t(ov_view[i])].px[i]);
            ok = ray.ok();
            if (ok)
                pb.unknowns.push_back({*ray, std::max(1.0, depth_along(*ray, vt.pos_last_mm[i]))});
        }
        if (!ok)
            continue;
        for (size_t i : members) {
            for (int k = 0; k < 4; ++k) {
                const int32_t j = T.neighbours[i][size_t(k)];
                if (j < 0 || !last_len_ok(i, size_t(j)))
                    continue;
                const double len = dist(vt.pos_last_mm[i], vt.pos_last_mm[size_t(j)]);
                if (cur.state[size_t(j)] == 0) {
                    pb.fixed_mm.push_back(cur.pos_mm[size_t(j)]);
                    pb.edges.push_back({unknown_of[i], int(pb.fixed_mm.size() - 1), true, len});
                } else if (ov_view[size_t(j)] >= 0 && comp[size_t(j)] == comp[i] && size_t(j) > i) {
                    pb.edges.push_back({unknown_of[i], unknown_of[size_t(j)], false, len});
                }
            }
        }
        // Bends: every three consecutive corners of a grid line that touch this group, each
        // fixed or in the group and all known last frame; added once, by its first member.
        auto in_group = [&](int32_t j) { return j >= 0 && comp[size_t(j)] == comp[members[0]]; };
        auto usable = [&](int32_t j) {
            return j >= 0 && vt.state_last[size_t(j)] <= 2 &&
                   (cur.state[size_t(j)] == 0 || in_group(j));
        };
        if (prm.one_view_bend_weight > 0) {
            for (size_t i : members) {
                for (int axis = 0; axis < 2; ++axis) {
                    const int32_t fwd = T.neighbours[i][size_t(axis)];
                    const int32_t back = T.neighbours[i][size_t(axis + 2)];
                    // The triples (back2, back, i), (back, i, fwd), (i, fwd, fwd2).
                    const int32_t back2 =
                        back >= 0 ? T.neighbours[size_t(back)][size_t(axis + 2)] : -1;
                    const int32_t fwd2 = fwd >= 0 ? T.neighbours[size_t(fwd)][size_t(axis)] : -1;
                    const std::array<std::array<int32_t, 3>, 3> triples{{{back2, back, int32_t(i)},
                                                                         {back, int32_t(i), fwd},
                                                                         {int32_t(i), fwd, fwd2}}};
                    for (const auto& t : triples) {
                        if (!usable(t[0]) || !usable(t[1]) || !usable(t[2]))
                            continue;
                        const int32_t first = in_group(t[0]) ? t[0] : in_group(t[1]) ? t[1] : t[2];
                        if (size_t(first) != i)
                            continue;
                        OneViewBend b;
                        b.weight = prm.one_view_bend_weight;
                        const cv::Point3d tgt = vt.pos_last_mm[size_t(t[0])] -
                                                2.0 * vt.pos_last_mm[size_t(t[1])] +
                                                vt.pos_last_mm[size_t(t[2])];
                        b.target_mm = cv::Vec3d(tgt.x, tgt.y, tgt.z);
                        for (int q = 0; q < 3; ++q) {
                            const size_t j = size_t(t[size_t(q)]);
                            b.fixed[q] = !in_group(int32_t(j));
                            if (b.fixed[q]) {
                                pb.fixed_mm.push_back(cur.pos_mm[j]);
                                b.idx[q] = int(pb.fixed_mm.size() - 1);
                            } else {
                                b.idx[q] = unknown_of[j];
                            }
                        }
                        pb.bends.push_back(b);
                    }
                }
            }
        }
        auto sol = solve_one_view(pb, prm.one_view);
        if (!sol)
            continue;
        newton_iterations = std::max(newton_iterations, sol->iterations);
        // Accepted when it converged and every edge is back near its length (a stretch the
        // fabric can make in a frame).
        if (!sol->converged || sol->max_residual_mm > prm.max_edge_change_mm)
            continue;
        // A pinned corner (a group of its own): where it continues its grid line.
        if (pinned[members[0]] && !continues_line(members[0], sol->points_mm[0]))
            continue;
        // A group with no valid corner to hold it has only its edge lengths to fix its depth
        // (a patch seen in one view, away from the lattice): a tilted patch further along the rays
        // fits them too. It was seen 40 mm off; kept only where it stays near its prediction.
        if (pb.fixed_mm.empty()) {
            bool near = true;
            for (size_t q = 0; q < members.size() && near; ++q)
                near = dist(sol->points_mm[size_t(unknown_of[members[q]])],
                            cur.pos_pred_mm[members[q]]) <= kFloatingJumpFraction * mu;
            if (!near)
                continue;
        }
        for (size_t i : members) {
            cur.state[i] = 1;
            cur.pos_mm[i] = sol->points_mm[size_t(unknown_of[i])];
        }
    }

    // 6.4: the rest, from the lattice around them (positions of the last frame where known).
    fill_prev.resize(n);
    fill_cur.resize(n);
    fill_prev_known.resize(n);
    fill_cur_known.resize(n);
    size_t holes = 0;
    for (size_t i = 0; i < n; ++i) {
        fill_prev[i] = cv::Point3f(vt.pos_last_mm[i]);
        fill_prev_known[i] = vt.state_last[i] <= 1 ? 1 : vt.state_last[i] == 2 ? 2 : 0;
        fill_cur[i] = cv::Point3f(cur.pos_mm[i]);
        // A pinned estimate (one edge) is reported but holds no hole: on a closed sleeve, filled
        // from the edge of what is visible, the hidden back followed its error (state-2 RMSE 7-11
        // -> 18-20 mm on four seam takes, 17.7 -> 22.3 mm on a fifth).
        fill_cur_known[i] = cur.state[i] == 0 ? 1 : cur.state[i] == 1 && !pinned[i] ? 2 : 0;
        holes += cur.state[i] > 1;
    }
    if (holes == 0)
        return;
    auto nf = filler.fill(T, prm.fill_method, fill_prev, fill_prev_known, fill_cur, fill_cur_known,
                          filled);
    if (!nf)
        return;
    for (size_t i = 0; i < n; ++i) {
        if (cur.state[i] > 1 && filled[i])
            cur.state[i] = 2, cur.pos_mm[i] = cv::Point3d(fill_cur[i]);
    }
}

// Corners that come into view (the arm turns) join the lattice: at each valid border corner, the
// missing grid neighbour is predicted in 3D by continuing the grid line through it (at the
// curvature of its last three corners where there are three: on a sleeve the line turns by
// nearly half a radian a square, and a straight continuation misses by 0.4 of a square), projected
// into both views, searched there with the kind a neighbour must have, triangulated, and accepted
// only if its edges pass the edge statistics and it continues the line. Corners that joined are
// border corners themselves: the passes repeat until nothing joins, so several rows that came into
// view at once (the first frame, after an occlusion) join in the same frame.
void Tracker::Impl::extend(const cv::Mat* img[2]) {
    ext_memo[0].clear();
    ext_memo[1].clear();
    for (int pass = 0; pass < kExtendPasses; ++pass) {
        if (extend_pass(img) == 0)
            break;
    }
}

namespace {

// The next corner of a grid line through x3, x2, x1 (in that order), continuing it at constant
// curvature: the last edge turned as the one before turned into it (Rodrigues' formula). Exact on
// a circular cross-section; a quadratic misses by r theta^3 there (3.6 mm on a 45 mm sleeve with
// 20 mm squares), a straight line by r theta^2.
cv::Point3d continue_arc(const cv::Point3d& x1, const cv::Point3d& x2, const cv::Point3d& x3) {
    const cv::Vec3d e1(x1 - x2), e2(x2 - x3);
    const double n1 = cv::norm(e1), n2 = cv::norm(e2);
    if (!(n1 > 0) || !(n2 > 0))
        return 2.0 * x1 - x2;
    cv::Vec3d axis = e2.cross(e1) * (1.0 / (n1 * n2));
    const double s = cv::norm(axis), c = e2.dot(e1) / (n1 * n2);
    if (!(s > 1e-9))
        return 2.0 * x1 - x2;
    axis *= 1.0 / s;
    const cv::Vec3d e0 = e1 * c + axis.cross(e1) * s + axis * (axis.dot(e1) * (1.0 - c));
    return x1 + cv::Point3d(e0[0], e0[1], e0[2]);
}

}  // namespace

bool Tracker::Impl::ext_search(int v, const cv::Mat& img, const std::vector<cv::Point2f>& where,
                               std::vector<XCornerFix>& out, std::vector<uint8_t>& loose) {
    auto& memo = ext_memo[size_t(v)];
    const size_t m = where.size();
    out.resize(m);
    loose.assign(m, 0);
    ext_miss.clear();
    ext_miss_where.clear();
    ext_miss_radius.clear();
    ext_miss_small.clear();
    ext_miss_grazing.clear();
    for (size_t q = 0; q < m; ++q) {
        const SearchKey k =
            SearchKey::of(where[q], each_radius[q], uint8_t(each_small[q] | each_grazing[q]));
        const auto it = std::lower_bound(memo.begin(), memo.end(), SearchMemo{k, {}});
        if (it != memo.end() && it->key == k) {
            out[q] = it->fix;
            loose[q] = it->loose;
            continue;
        }
        ext_miss.push_back(q);
        ext_miss_where.push_back(where[q]);
        ext_miss_radius.push_back(each_radius[q]);
        ext_miss_small.push_back(each_small[q]);
        ext_miss_grazing.push_back(each_grazing[q]);
    }
    if (ext_miss.empty())
        return true;
    if (!refine_each(img, ext_miss_where, ext_miss_radius, ext_miss_small, ext_miss_fix))
        return false;
    ext_miss_loose.assign(ext_miss.size(), 0);
    for (size_t e = 0; e < ext_miss.size(); ++e)
        ext_miss_loose[e] = ext_miss_fix[e].found && (ext_miss_small[e] & kGrazing);
    // The fallback's window allows about the square the first window did.
    if (!small_ring_fallback(
            img, ext_miss_where, prm.max_search_radius_px, ext_miss_fix,
            [&](size_t q) {
                return ext_miss_small[q] & kSmallRing ? 0.f : float(2 * ext_miss_radius[q]);
            },
            kFaint, &ext_miss_grazing, &ext_miss_loose))
        return false;
    // Where neither ring found it, the search adapted to the foreshortening, as for the
    // tracked corners.
    if (prm.affine_search) {
        af_idx.clear();
        af_pred.clear();
        for (size_t e = 0; e < ext_miss.size(); ++e) {
            const auto& sd = each_side[ext_miss[e]];
            if (ext_miss_fix[e].found || ext_miss_fix[e].reason == XCornerReject::outside_image ||
                !oblique_square(sd.data()))
                continue;
            af_idx.push_back(e);
            af_pred.push_back({ext_miss_where[e], sd[0], sd[1]});
        }
        if (!affine_search(img, ext_miss_fix))
            return false;
    }
    for (size_t e = 0; e < ext_miss.size(); ++e) {
        out[ext_miss[e]] = ext_miss_fix[e];
        loose[ext_miss[e]] = ext_miss_loose[e];
        memo.push_back({SearchKey::of(ext_miss_where[e], ext_miss_radius[e],
                                      uint8_t(ext_miss_small[e] | ext_miss_grazing[e])),
                        ext_miss_fix[e], ext_miss_loose[e]});
    }
    // A whole sort, not a merge: std::inplace_merge takes a temporary buffer (an allocation per
    // frame); the memo holds a few hundred searches.
    std::sort(memo.begin(), memo.end());
    return true;
}

// A row that comes back into view round the sleeve at 60-70 deg is dark where it turns from the
// lamp and its far squares are narrow, as a tracked corner turning away is (grazing_xc): on stress
// seed 17 a row at 67-70 deg, found by the grazing checks at its true projections, waited 13
// frames for the strict ones. The extension's searches take the grazing checks where the line
// they continue turns away from the view between TrackerParams::grazing_above_deg and
// grazing_below_deg:
// - the continued step's 3D direction at least grazing_above_deg from square to the line of
//   sight (its image is foreshortened by the cosine of that);
// - shorter in the image than the step before it: a line turning towards the view is not
//   turning away (from a corner at 60 deg to one at 34 on stress seed 2, the looser checks took
//   a junction of the occluder's edge, 7 mm off);
// - the tangent at the new corner (half a step on along the arc) within grazing_below_deg: past
//   it, at 73-76 deg, the seam scenario's closing sleeve took junctions whose fill drifted
//   165-188 mm, and a corner 6 mm off joined at 86 deg on the rest scenario.
bool Tracker::Impl::turning_away(int v, size_t p, float step_px) const {
    if (!(grazing_cos[0] > grazing_cos[1]))
        return false;
    const MeshTopology& T = *topo;
    const ExtendProposal& pr = ext_props[p];
    const cv::Point3d& X1 = vt.pos_last_mm[pr.from];
    const cv::Vec3d t(ext_pred_mm[p] - X1);
    const cv::Vec3d ray(ext_pred_mm[p] - centre_mm[size_t(v)]);
    const double lt = cv::norm(t), lr = cv::norm(ray);
    if (!(lt > 0 && lr > 0) || !(cv::norm(t.cross(ray)) < grazing_cos[0] * lt * lr))
        return false;
    const int dir = step_dir(pr);
    const int32_t back = T.neighbours[pr.from][size_t((dir + 2) % 4)];
    const auto& w = vt.view[size_t(v)];
    if (back < 0 || !w.found[size_t(back)] ||
        !(step_px < float(cv::norm(w.px[pr.from] - w.px[size_t(back)]))))
        return false;
    const cv::Vec3d tn = 1.5 * t - 0.5 * cv::Vec3d(X1 - vt.pos_last_mm[size_t(back)]);
    const double ln = cv::norm(tn);
    return ln > 0 && cv::norm(tn.cross(ray)) >= grazing_cos[1] * ln * lr;
}

size_t Tracker::Impl::extend_pass(const cv::Mat* img[2]) {
    const MeshTopology& T = *topo;
    const size_t n = T.vertex_count();
    auto& props = ext_props;
    auto& where = ext_where;
    props.clear();
    ext_proposed.clear();
    where[0].clear();
    where[1].clear();
    ext_pred_mm.clear();
    auto valid = [&](int32_t j) { return j >= 0 && cur.valid[size_t(j)] != 0; };
    // The parallel grid line beside corner i, in direction k: a valid neighbour a across the line
    // whose own neighbour b in direction k is valid (found in the left view: its step is measured
    // there), or {-1, -1}.
    auto beside = [&](size_t i, int k) -> std::pair<int32_t, int32_t> {
        for (int side : {(k + 1) % 4, (k + 3) % 4}) {
            const int32_t a = T.neighbours[i][size_t(side)];
            if (!valid(a))
                continue;
            const int32_t b = T.neighbours[size_t(a)][size_t(k)];
            if (valid(b) && vt.view[0].found[size_t(a)] && vt.view[0].found[size_t(b)])
                return {a, b};
        }
        return {-1, -1};
    };
    for (size_t i = 0; i < n; ++i) {
        if (!cur.valid[i] || !vt.view[0].found[i] || !vt.view[1].found[i])
            continue;
        for (int k = 0; k < 4; ++k) {
            // A neighbour the lattice has but did not find in both views this frame (one that
            // comes back round a closed sleeve, or out of a long occlusion, where its own
            // prediction is stale) is looked for as a new corner would be, and found again.
            const int32_t there = T.neighbours[i][size_t(k)];
            if (there >= 0 && (cur.valid[size_t(there)] || (vt.view[0].found[size_t(there)] &&
                                                            vt.view[1].found[size_t(there)])))
                continue;
            const cv::Point2i uv = there >= 0 ? T.grid_uv[size_t(there)] : T.grid_uv[i] + kStep[k];
            if ((there < 0 && known.count(key(uv))) || !ext_proposed.insert(key(uv)))
                continue;
            const int32_t back = T.neighbours[i][size_t((k + 2) % 4)];
            if (!valid(back)) {
                // No line behind it (a corner at a lattice's corner, or next to a hole): the step
                // of a parallel grid line beside it, from its neighbour there to that one's
                // neighbour in the same direction, continued from this corner.
                const auto [a, b] = beside(i, k);
                if (a >= 0) {
                    const cv::Point3d pred =
                        vt.pos_last_mm[i] + (vt.pos_last_mm[size_t(b)] - vt.pos_last_mm[size_t(a)]);
                    const cv::Point2f step = vt.view[0].px[size_t(b)] - vt.view[0].px[size_t(a)];
                    props.push_back({uv, i, float(cv::norm(step)), false, there});
                    ext_pred_mm.push_back(pred);
                }
                continue;
            }
            const int32_t back2 = T.neighbours[size_t(back)][size_t((k + 2) % 4)];
            const cv::Point3d& X1 = vt.pos_last_mm[i];
            const cv::Point3d& X2 = vt.pos_last_mm[size_t(back)];
            const bool curved = valid(back2);
            cv::Point3d pred =
                curved ? continue_arc(X1, X2, vt.pos_last_mm[size_t(back2)]) : 2.0 * X1 - X2;
            if (!curved) {
                // Two corners of a line alone continue it straight, a third of a square off on a
                // sleeve: where a parallel line beside it already has the next corner, its step
                // is the curved one.
                if (const auto [a, b] = beside(i, k); a >= 0)
                    pred = X1 + (vt.pos_last_mm[size_t(b)] - vt.pos_last_mm[size_t(a)]);
            }
            const cv::Point2f step = vt.view[0].px[i] - vt.view[0].px[size_t(back)];
            props.push_back({uv, i, float(cv::norm(step)), curved, there});
            ext_pred_mm.push_back(pred);
        }
    }
    if (props.empty())
        return 0;
    // Where the line continues in each view: the 3D continuation projected (with the lens), so
    // that a row turning away, whose squares shrink in the image, is looked for where it is.
    for (int v = 0; v < 2; ++v)
        project(v, ext_pred_mm, where[size_t(v)]);
    // Most proposals find nothing (the fabric's edge, the far side of the arm): the left view is
    // searched first, and the right one only where the left found a corner of the other kind near
    // the continued line. The window is what that acceptance test allows.
    // Each proposal's window: a third of the step it predicts in that view (the continued line is
    // good to a tenth of a square; a wider window lets the corner it continues from, brighter
    // where the surface turns away, take the search); the small ring where the squares there are
    // narrow; the extension's response threshold (TrackerParams::extension_min_response).
    auto windows = [&](int v, const std::vector<size_t>* subset) {
        const size_t m = subset ? subset->size() : props.size();
        each_radius.resize(m);
        each_small.resize(m);
        each_side.resize(m);
        each_grazing.resize(m);
        for (size_t q = 0; q < m; ++q) {
            const size_t p = subset ? (*subset)[q] : q;
            const size_t from = props[p].from;
            const cv::Point2f along = where[size_t(v)][p] - vt.view[size_t(v)].px[from];
            const float step = float(cv::norm(along));
            // The side across (for the affine search): from's offset to a neighbour least
            // parallel to the step.
            cv::Point2f across_px(std::numeric_limits<float>::quiet_NaN(), 0.f);
            const auto& wv = vt.view[size_t(v)];
            double best = 2;
            for (int k = 0; k < 4 && prm.affine_search; ++k) {
                if (!wv.has_nb_offset_px[from][size_t(k)])
                    continue;
                const cv::Point2f o = wv.nb_offset_px[from][size_t(k)];
                const double c =
                    std::fabs(double(o.dot(along))) / (cv::norm(o) * double(step) + 1e-9);
                if (c < best)
                    best = c, across_px = o;
            }
            each_side[q] = {along, across_px};
            float side = step;
            const float across = shortest_edge_px(v, from);
            if (across < side)
                side = across;
            each_grazing[q] = turning_away(v, p, step) ? kGrazing : uint8_t{0};
            each_small[q] =
                uint8_t((small_squares(side) ? kSmallRing | each_grazing[q] : 0) | kFaint);
            each_radius[q] =
                uint8_t(std::clamp(int(std::ceil(0.34f * step)), 2, prm.max_search_radius_px));
        }
    };
    windows(0, nullptr);
    auto& left_fx = ext_left_fix;
    if (!ext_search(0, *img[0], where[0], left_fx, ext_left_loose))
        return 0;
    auto& left_ok = ext_left_ok;
    auto& right_where = ext_right_where;
    left_ok.clear();
    right_where.clear();
    for (size_t p = 0; p < props.size(); ++p) {
        const XCornerFix& f = left_fx[p];
        const size_t from = props[p].from;
        const float step_px = props[p].step_px;
        // An edge neighbour is of the other kind than the corner it continues from; found near
        // where the line predicts it, and not back on the corner it continues from.
        if (!f.found || same_kind(f.corner.bright_angle, vt.view[0].bright_angle[from]) ||
            cv::norm(f.corner.position_px - where[0][p]) > 0.4 * step_px ||
            cv::norm(f.corner.position_px - vt.view[0].px[from]) < 0.3 * step_px) {
            // Nothing there. Searched again next frame: every border position, every frame (a
            // back-off made turning rows join late; the extension is a tenth of the frame's time).
            continue;
        }
        left_ok.push_back(p);
        right_where.push_back(where[1][p]);
    }
    if (left_ok.empty())
        return 0;
    auto& right_fx = ext_right_fix;
    windows(1, &left_ok);
    if (!ext_search(1, *img[1], right_where, right_fx, ext_right_loose))
        return 0;
    // Copied only when a corner joins (the lattice grows: a new topology is made anyway).
    std::vector<cv::Point2i> grid;
    size_t refound = 0;
    auto& one = ext_one;
    one.resize(1);
    for (size_t q = 0; q < left_ok.size(); ++q) {
        const size_t p = left_ok[q];
        const size_t from = props[p].from;
        const XCornerFix* f2[2] = {&left_fx[p], &right_fx[q]};
        if (!f2[1]->found || same_kind(f2[1]->corner.bright_angle, vt.view[1].bright_angle[from]))
            continue;
        cv::Point2d nmz[2];
        cv::Point2f at[2];
        int8_t polarity[2];
        uint16_t angle[2];
        for (int v = 0; v < 2; ++v) {
            at[v] = f2[v]->corner.position_px;
            polarity[v] = f2[v]->corner.polarity;
            angle[v] = f2[v]->corner.bright_angle;
            one[0] = cv::Point2d(at[v]);
            normalize_points(calib, v, one);
            nmz[v] = one[0];
        }
        if (epipolar_px(nmz[0], nmz[1]) > prm.max_epipolar_px)
            continue;
        cv::Point3d X;
        if (!triangulate_dlt(nv, nmz, 2, X))
            continue;
        // Where the fabric is stretched past the band (the outer side of a bent elbow), an edge of
        // the new corner in direction k may match the lattice's edge beside it instead: the
        // edge behind the corner it continues from along its line, else the parallel edge
        // there.
        const int dir = step_dir(props[p]);
        // (For an edge to another lattice neighbour nb, also the edge after nb on the same line:
        // the parallel edge beside it may be hidden.)
        auto edge_fits = [&](double d, int k, int32_t nb = -1) {
            if (edge_ok(d, 0.f))
                return true;
            const int32_t ref = T.neighbours[from][size_t(k == dir ? (k + 2) % 4 : k)];
            if (valid(ref) &&
                stretched_edge_ok(d, dist(vt.pos_last_mm[from], vt.pos_last_mm[size_t(ref)])))
                return true;
            const int32_t next = nb >= 0 ? T.neighbours[size_t(nb)][size_t(k)] : -1;
            return valid(next) && stretched_edge_ok(d, dist(vt.pos_last_mm[size_t(nb)],
                                                            vt.pos_last_mm[size_t(next)]));
        };
        if (!edge_fits(dist(X, vt.pos_last_mm[from]), dir))
            continue;
        // The surface is smooth: the new corner continues the 3D line through its neighbours (a
        // corner one square off sideways misses by a square; the arc's continuation by a tenth
        // of one).
        if (dist(X, ext_pred_mm[p]) > (props[p].curved ? 0.35 : 0.5) * mu)
            continue;
        // Every other lattice neighbour the new corner has must agree with the edge statistics,
        // and it must not be a corner the lattice has already (a lattice that wrapped around).
        bool consistent = true;
        for (int k = 0; k < 4 && consistent; ++k) {
            auto it = index_of.find(key(props[p].uv + kStep[k]));
            if (it == index_of.end() || it->second == from || !cur.valid[it->second])
                continue;
            consistent = edge_fits(dist(X, vt.pos_last_mm[it->second]), k, int32_t(it->second));
        }
        // Against the corners measured this frame only: a lost corner's last position is stale,
        // and may lie where the surface has moved on.
        // (Nor against the corner found again itself, where its one-view estimate is.)
        for (size_t j = 0; j < vt.pos_last_mm.size() && consistent; ++j) {
            if ((j < cur.state.size() && cur.state[j] > 1) || int64_t(j) == props[p].refind)
                continue;
            consistent = dist(X, vt.pos_last_mm[j]) >= 0.5 * mu;
        }
        if (!consistent)
            continue;
        if (props[p].refind >= 0) {
            const size_t j = size_t(props[p].refind);
            vt.refound(j, X, at, angle);
            cur.state[j] = 0;
            loose[j] = ext_left_loose[p] | ext_right_loose[q];
            cur.pos_mm[j] = X;
            cur.valid[j] = 1;  // a border corner for the next pass
            ++refound;
            continue;
        }
        if (grid.empty())
            grid = T.grid_uv;
        grid.push_back(props[p].uv);
        known.insert(key(props[p].uv));
        index_of[key(props[p].uv)] = vt.pos_last_mm.size();
        add_vertex(X, at, polarity, angle);
        cur.valid.push_back(1);  // a border corner for the next pass
        loose.push_back(ext_left_loose[p] | ext_right_loose[q]);
    }
    if (grid.empty())
        return refound;
    const size_t joined = grid.size() - n;
    topo = std::make_shared<MeshTopology>(MeshTopology::from_grid(std::move(grid), T.period));
    return joined + refound;
}

std::shared_ptr<const MeshTopology> Tracker::topology() const {
    return impl_->topo;
}
const std::vector<cv::Point2f>& Tracker::image_points(int view) const {
    return impl_->vt.view[size_t(view & 1)].px;
}
const std::vector<uint8_t>& Tracker::found(int view) const {
    return impl_->vt.view[size_t(view & 1)].found;
}
TrackerSnapshot Tracker::snapshot() const {
    const Impl& m = *impl_;
    TrackerSnapshot s;
    const size_t n = m.topo->vertex_count();
    s.frames = m.frames;
    s.grid_uv = m.topo->grid_uv;
    s.pos_mm.resize(n);
    for (size_t i = 0; i < n; ++i)
        s.pos_mm[i] = cv::Point3f(m.vt.pos_last_mm[i]);
    s.state = m.vt.state_last;
    s.state.resize(n, 0);
    for (size_t v = 0; v < 2; ++v) {
        s.px[v] = m.vt.view[v].px;
        s.found[v] = m.vt.view[v].found;
        s.polarity[v] = m.vt.view[v].polarity;
        s.bright[v] = m.vt.view[v].bright_angle;
    }
    return s;
}

Status Tracker::restore(const TrackerSnapshot& s) {
    Impl& m = *impl_;
    const size_t n = s.vertex_count();
    const auto& rest_uv = m.topo->grid_uv;
    bool sizes = s.pos_mm.size() == n && s.state.size() == n;
    for (size_t v = 0; v < 2; ++v)
        sizes = sizes && s.px[v].size() == n && s.found[v].size() == n &&
                s.polarity[v].size() == n && s.bright[v].size() == n;
    if (!sizes)
        return make_error(Errc::invalid_argument, "tracker snapshot: per-vertex arrays of " +
                                                      std::to_string(n) +
                                                      " vertices differ in size");
    if (m.frames != 0 || n < rest_uv.size() ||
        !std::equal(rest_uv.begin(), rest_uv.end(), s.grid_uv.begin()))
        return make_error(Errc::invalid_argument,
                          "tracker snapshot: not of this rest model (its first vertices differ), "
                          "or the tracker has tracked already");
    std::unordered_set<int64_t> seen;
    for (size_t i = 0; i < n; ++i) {
        if (!seen.insert(m.key(s.grid_uv[i])).second)
            return make_error(Errc::invalid_argument,
                              "tracker snapshot: grid corner (" + std::to_string(s.grid_uv[i].x) +
                                  "," + std::to_string(s.grid_uv[i].y) + ") twice");
        const cv::Point3f& X = s.pos_mm[i];
        if (!std::isfinite(X.x) || !std::isfinite(X.y) || !std::isfinite(X.z) ||
            s.state[i] >= kVertexStateCount)
            return make_error(
                Errc::invalid_argument,
                "tracker snapshot: vertex " + std::to_string(i) + ": bad position or state");
    }
    // Rebuild every per-vertex array as the lattice had grown, then take the last frame's values.
    const size_t rest_n = rest_uv.size();
    m.vt.clear();
    m.known.clear();
    m.index_of.clear();
    for (size_t i = 0; i < n; ++i) {
        const cv::Point2f p[2] = {s.px[0][i], s.px[1][i]};
        const int8_t polarity[2] = {s.polarity[0][i], s.polarity[1][i]};
        const uint16_t angle[2] = {s.bright[0][i], s.bright[1][i]};
        m.add_vertex(cv::Point3d(s.pos_mm[i]), p, polarity, angle);
        m.known.insert(m.key(s.grid_uv[i]));
        m.index_of[m.key(s.grid_uv[i])] = i;
        m.vt.state_last[i] = s.state[i];
        m.vt.unmeasured[i] =
            s.state[i] <= 1 ? 0 : Impl::VertexTrack::kLongGap;  // since when: unknown
        for (size_t v = 0; v < 2; ++v)
            m.vt.view[v].found[i] = s.found[v][i] ? 1 : 0;
    }
    if (n != rest_n)
        m.topo = std::make_shared<MeshTopology>(MeshTopology::from_grid(s.grid_uv, m.topo->period));
    m.prev_img[0].release();
    m.prev_img[1].release();
    m.frames = s.frames;
    return {};
}

double Tracker::mu_mm() const {
    return impl_->mu;
}
double Tracker::sigma_mm() const {
    return impl_->sigma;
}

}  // namespace skincap::core
