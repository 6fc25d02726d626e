// SPDX-License-Identifier: Apache-2.0
#include <gtest/gtest.h>

#include "skincap/hal/sim/prerendered_source.hpp"

namespace skincap::hal::sim {
namespace {

// The truth served with a pulse is the scene's truth at the time of the frame that pulse shows,
// including on the way back of the ping-pong.
TEST(PrerenderedSource, ServesEachFrameWithItsGroundTruth) {
    core::SceneConfig sc;
    sc.scenario = core::Scenario::occlusion;
    sc.image_size = {320, 240};
    auto scene = core::SuitScene::create(sc);
    ASSERT_TRUE(scene.ok()) << scene.error().message;
    uint32_t calls = 0;
    PrerenderedSource src(*scene, 4, 60.0, 2000, [&](uint32_t k, uint32_t n) {
        EXPECT_EQ(n, 4u);
        EXPECT_EQ(k, ++calls);
    });
    EXPECT_EQ(calls, 4u);
    // 0 1 2 3 2 1 0 1
    const uint32_t want[] = {0, 1, 2, 3, 2, 1, 0, 1};
    for (uint64_t k = 0; k < 8; ++k) {
        ASSERT_EQ(src.frame_of(k), want[k]) << k;
        const auto gt = scene->ground_truth(src.scene_time_ns(k));
        const auto& served = src.ground_truth(k);
        ASSERT_EQ(served.size(), gt.size()) << k;
        ASSERT_FALSE(gt.empty());
        for (size_t i = 0; i < gt.size(); ++i) {
            EXPECT_EQ(served[i].u, gt[i].u);
            EXPECT_EQ(served[i].v, gt[i].v);
            EXPECT_EQ(served[i].pos_mm, gt[i].pos_mm) << k << " " << i;
            EXPECT_EQ(served[i].vis_left, gt[i].vis_left);
            EXPECT_EQ(served[i].vis_right, gt[i].vis_right);
        }
    }
    // The scene moves: frames 0 and 3 have different truths.
    EXPECT_NE(src.ground_truth(0)[0].pos_mm, src.ground_truth(3)[0].pos_mm);
}

}  // namespace
}  // namespace skincap::hal::sim
