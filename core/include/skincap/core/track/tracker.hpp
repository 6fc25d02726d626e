// SPDX-License-Identifier: Apache-2.0
// Per-frame tracking and reconstruction (paper sections 5.2, 6, 6.2): every lattice corner is
// predicted from its previous 3D motion, found again on its X-corner in both views (so tracking
// never drifts), triangulated, and checked by the validity criterion. Corners that fail are
// estimated from the one view that still sees them (6.3, state 1) or interpolated from the lattice
// (6.4, state 2); the estimates guide the search where they reappear (6.5). Corners that come into
// view later join the lattice with their grid coordinates once they pass the edge statistics:
// from frame 0 on, in repeated passes (several rows in one frame), each predicted by continuing a
// grid line at its curvature. Where squares are foreshortened (grazing angles) corners are found
// with a smaller X-corner ring in a window within half a square; a corner whose predicted surface
// faces away from a view is not looked for there (the front of a sleeve that turned it away).
// On a closed sleeve (a rest model with a period, close_around) grid coordinates are taken across
// the seam: the lattice, growing as the arm turns, meets the corners it started from there and
// finds them again, with their identity, instead of adding them twice.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "skincap/core/base/calibration.hpp"
#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"
#include "skincap/core/track/hole_filling.hpp"
#include "skincap/core/track/one_view.hpp"
#include "skincap/core/track/rest_model.hpp"
#include "skincap/core/track/xcorner.hpp"

namespace skincap::core {

// Time source for the per-stage times of the report. core has no clock: the caller lends one.
class StageClock {
  public:
    virtual ~StageClock() = default;
    virtual int64_t now_ns() = 0;
};

struct TrackerParams {
    XCornerParams xcorner;
    int min_search_radius_px = 3;  // X-corner search window around the prediction [px] ...
    int max_search_radius_px = 8;  // ... grown with the predicted image motion, capped
    // Paper (1): mu - c sigma <= d_ij <= mu + c sigma. Where the fabric stretches past it (the
    // outer side of a bending elbow), an edge may go up to twice as far from mu while it keeps to
    // its own recent length, or, without one, to the length of the lattice's edge beside it.
    double validity_c = 2.5;
    // The paper's sigma comes from a real suit's uneven stretch at rest (2.5 mm of 25 mm). A suit
    // that is evenly stretched at rest gives a sigma of measurement noise only, which would flag
    // every bulge: sigma is floored at this fraction of mu (the fabric's elasticity).
    double elasticity = 0.12;
    // Frame-to-frame change of an edge, beyond which the edge fails too [mm]. Catches a gross error
    // (a tracker on the wrong corner, a false match) long before the global band does.
    double max_edge_change_mm = 3.0;
    double max_epipolar_px = 2.0;  // a pair of fixes farther from epipolar geometry is rejected
    bool extend_lattice = true;    // join corners that come into view
    // Grazing angles: a corner whose squares are narrower than this in a view (its shortest edge
    // to a lattice neighbour there) is looked for with the small X-corner ring (radius 3,
    // xcorner_params_for_ring_radius) and a search window within half a square, so that the next
    // corner along the foreshortened direction, of the other kind, cannot be taken instead [px].
    float small_ring_below_px = 13.0f;
    // Grazing angles, a known corner as it turns away: where neither ring found a corner that was
    // found in a view in the last frame and whose predicted surface faces that camera at an angle
    // between these two, the small ring looks again with looser checks (its boundaries may bend
    // where the squares beyond it curve out of sight, and half the response where they turn from
    // the light). Only corners already tracked: at an occluder's edge, a corner hidden in the last
    // frame, the looser checks took a junction of the edge 8.9 mm off (stress seed 2). Not past
    // 70 deg: followed to 75 deg, the edge of a closed sleeve fed the fill of its hidden back
    // positions whose drift, 240 frames on, put a column found again across the seam 60 mm off
    // (an identity error; the seam scenario). The extension's searches take the same checks
    // where the grid line they continue turns away from the view between these two angles (a row
    // coming back round the sleeve at 60-70 deg, lost while it was out of sight; stress seeds
    // 1-24 at 60-70 deg 95.5 -> 97.0 %, at 70-75 deg 65.0 -> 68.7 %, identity errors 0; Tracker
    // test RowComingBackAtAGrazingAngleJoins). Equal: never.
    float grazing_above_deg = 45.0f;
    float grazing_below_deg = 70.0f;
    // Grazing angles, where neither ring found a corner whose square the image squeezes (half as
    // wide one way as the other, or under small_ring_below_px): the search adapted to the local
    // foreshortening (refine_xcorners_affine), the square from the lattice around it, for a
    // tracked corner whose predicted surface faces that view at 55-80 deg and for a corner the
    // extension looks for. At 70-75 deg, at the true projections on stress seed 3, the rings find
    // 1.3 % of the corners and the affine search 61.5 % (Tracker test
    // AffineSearchFindsGrazingCornersAtTheirTrueProjections). Off by default: on stress seeds
    // 1-24 it takes the share reported at 70-75 deg from 62.6 to 66.7 % (seed 7: 31.5 -> 47.2 %),
    // but the corners it adds are less precise than state 0's target there (seed 2's state-0 RMSE
    // at 70-75 deg 0.41 -> 0.51 mm; 60-75 deg over 0.3 mm on one more seed of 1-24), seed 18 gets
    // a row of one-view estimates 9-12 mm off for a frame, and on the seam scenario, dropping its
    // one-view fixes (to avoid those estimates) cost an identity error; and it costs about a
    // third more per frame (bench_tracker's *Affine lines: most of it the extension's searches).
    bool affine_search = false;
    // The extension's X-corner searches (a corner joining the lattice, or found again next to
    // it) take peaks down to this response instead of xcorner.min_response (5 x ChESS R). A row
    // that turns away from the cameras turns away from the light too: its squares beyond the
    // corner go dark while those before it stay lit, and the opposite samples of the ring no
    // longer match, which takes the response below 600 although the X is plain (stress seed 22:
    // the row at 67-70 deg, never joined). A corner found so joins only as the extension's tests
    // allow (its kind, within 0.4 of a step of the continued line in the left view, the right
    // view's fix of the other kind, epipolar, the edge band, the 3D line's continuation, every
    // lattice neighbour's edge). 150, not 300: where the row also turns away from the lamp its
    // lit squares go dim and narrow, and the right view's response there was 134-213 on stress
    // seed 22 (the row at 68 deg, found in the left view, joined only 12 frames later); with 150
    // seeds 21 and 22 meet their targets and identity errors stay 0 on seeds 1-48 and the named
    // scenarios. The small ring takes 3/4 of it, as it does of xcorner's
    // (xcorner_params_for_ring_radius). Tracking keeps xcorner's threshold: a lower one there
    // made one-view estimates worse where a sleeve closes on itself.
    int32_t extension_min_response = 150;
    // Precision (issue 16, item 4): a corner triangulated in both views whose predicted error is
    // above this goes out in state 1, measured at reduced precision, instead of state 0: at
    // grazing angles, and on a noisy or blurred take (the prediction learns the take's own
    // precision; Tracker::Impl::grade_precision) [mm]. 0: every triangulated corner is state 0.
    // Not 0.1, issue 16's state-0 RMSE target at <= 60 deg (0.1 meets it on stress seeds 1-24,
    // where 0.15 leaves seeds 2 and 3 at 0.106 and 0.109 mm): 0.1 takes the state-0 coverage of
    // the rest, bulge, fast and flexion scenarios (Core I's target: 0.98; Tracker tests
    // RestIsTrackedExactly, BulgeFastAndFlexion) to 0.92-0.97.
    double state0_max_error_mm = 0.15;
    // Occlusions (paper 6.3, 6.4): corners that fail the criterion are estimated from one view
    // (state 1) or interpolated (state 2) instead of being reported lost.
    bool estimate_occluded = true;
    OneViewParams one_view;
    // Weight of the one-view bending terms (OneViewBend) against the edge lengths; 0 solves the
    // paper's edge-only problem.
    double one_view_bend_weight = 0.3;
    FillMethod fill_method = FillMethod::tti;
    // Tests only: called with each view's fixes (one per vertex, after the X-corner search) before
    // triangulation, to inject false matches and trackers latched onto an occluder and count how
    // many the validity criterion flags. Empty on the box.
    std::function<void(uint64_t frame_index, int view, std::vector<XCornerFix>& fixes)>
        fault_injection;
};

enum class TrackStage { refine = 0, triangulate = 1, validate = 2, occlusion = 3, extend = 4 };
constexpr int kTrackStages = 5;
const char* track_stage_name(TrackStage s);

// What a restarted tracker needs to go on where the last one stopped: the lattice as it had grown
// (corners that joined after the rest pose keep their grid coordinates, so their identity), and
// each corner's last position, image points and X-corner kind. Velocities and the images of the
// last frame are not kept: a resumed tracker predicts no motion for its first frame.
struct TrackerSnapshot {
    uint64_t frames = 0;               // frames the tracker had tracked
    std::vector<cv::Point2i> grid_uv;  // every vertex: the rest model's first, in its order
    std::vector<cv::Point3f> pos_mm;   // last position [mm, left camera]
    std::vector<uint8_t> state;        // last VertexState
    std::array<std::vector<cv::Point2f>, 2> px;   // last image point per view [px]
    std::array<std::vector<uint8_t>, 2> found;    // found on its X-corner in the last frame
    std::array<std::vector<int8_t>, 2> polarity;  // at rest (+1/-1, 0 unknown)
    std::array<std::vector<uint16_t>, 2> bright;  // last bright-sector bisector, 0xFFFF unknown

    size_t vertex_count() const { return grid_uv.size(); }
};

class Tracker {
  public:
    static Result<std::unique_ptr<Tracker>> create(const RestModel& rest,
                                                   const StereoCalibration& calib,
                                                   const TrackerParams& params);
    ~Tracker();
    Tracker(const Tracker&) = delete;
    Tracker& operator=(const Tracker&) = delete;

    // Tracks one stereo pair (CV_8UC1, the calibration's size) into out. Frame 0 of a take is the
    // rest pose itself. stage_ns (optional) receives the time of each stage.
    Status track(const cv::Mat& left, const cv::Mat& right, uint64_t frame_index,
                 int64_t capture_ns, MeshFrame& out, StageClock* clock = nullptr,
                 std::array<int64_t, kTrackStages>* stage_ns = nullptr);

    // The current topology (grows as corners join) and each view's corner positions [px] after the
    // last frame, with whether the corner was found on its X-corner in that view.
    std::shared_ptr<const MeshTopology> topology() const;
    const std::vector<cv::Point2f>& image_points(int view) const;
    const std::vector<uint8_t>& found(int view) const;
    // The state a restart resumes from (see TrackerSnapshot); restore() takes it into a tracker
    // created from the same rest model (its vertices must be the snapshot's first), which then
    // tracks its next frame from those positions. invalid_argument when it does not fit.
    TrackerSnapshot snapshot() const;
    Status restore(const TrackerSnapshot& s);
    double mu_mm() const;
    double sigma_mm() const;  // the floored sigma the criterion uses

  private:
    struct Impl;
    explicit Tracker(std::unique_ptr<Impl> impl);
    std::unique_ptr<Impl> impl_;
};

}  // namespace skincap::core
