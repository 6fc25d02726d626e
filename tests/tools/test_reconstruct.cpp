// SPDX-License-Identifier: Apache-2.0
// `skincap reconstruct` and `skincap score` end to end on a simulated take: PLY frames read back,
// accuracy scored, and bad input (a corrupt frame mid-take, no fabric, an existing output) refused
// with a message and a non-zero exit, leaving no half-written result in place.
#include <stdlib.h>  // mkdtemp

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "run_skincap.hpp"
#include "skincap/core/io/ply.hpp"
#include "skincap/core/io/take.hpp"

namespace {

namespace fs = std::filesystem;
using skincap::test::ProgramRun;
using skincap::test::quoted;
using skincap::test::run_skincap;

class ReconstructCommand : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        std::string templ = (fs::temp_directory_path() / "skincap-reconstruct-XXXXXX").string();
        ASSERT_NE(::mkdtemp(templ.data()), nullptr);
        tmp_ = templ;
        const ProgramRun sim =
            run_skincap("sim --scenario bulge --frames 8 --seed 2 --out " + quoted(tmp_ / "take"));
        ASSERT_EQ(sim.exit_code, 0) << sim.output;
    }
    static void TearDownTestSuite() {
        std::error_code ec;
        fs::remove_all(tmp_, ec);
    }
    static fs::path tmp_;
};
fs::path ReconstructCommand::tmp_;

TEST_F(ReconstructCommand, WritesOnePlyPerFrameAndScores) {
    const fs::path out = tmp_ / "mesh", ov = tmp_ / "overlay";
    const ProgramRun run = run_skincap("reconstruct --take " + quoted(tmp_ / "take") + " --out " +
                                       quoted(out) + " --overlay " + quoted(ov));
    ASSERT_EQ(run.exit_code, 0) << run.output;
    EXPECT_NE(run.output.find("reconstructed 8 frames"), std::string::npos) << run.output;
    size_t vertices = 0;
    for (int i = 0; i < 8; ++i) {
        char name[32];
        std::snprintf(name, sizeof name, "frame_%06d.ply", i);
        auto mesh = skincap::core::read_ply(out / name);
        ASSERT_TRUE(mesh.ok()) << mesh.error().message;
        EXPECT_EQ(mesh->frame_index, uint64_t(i));
        // Every vertex known to the lattice appears in every later frame.
        EXPECT_GE(mesh->pos_mm.size(), vertices);
        vertices = mesh->pos_mm.size();
        EXPECT_GT(mesh->report.state_counts[0], 50u);
        std::snprintf(name, sizeof name, "left_%06d.png", i);
        EXPECT_EQ(cv::imread((ov / name).string()).channels(), 3);
    }
    {
        // One row per frame for scripts (scripts/growth-picture.sh): frame, vertices, joined, ...
        std::ifstream csv(ov / "overlays.csv");
        std::string line;
        ASSERT_TRUE(std::getline(csv, line));
        EXPECT_EQ(line.rfind("frame,vertices,joined,back_to_0,", 0), 0u) << line;
        int rows = 0;
        while (std::getline(csv, line))
            ++rows;
        EXPECT_EQ(rows, 8);
    }
    EXPECT_TRUE(fs::exists(out / "rest_model.yml"));
    EXPECT_TRUE(fs::exists(out / "report.csv"));
    EXPECT_FALSE(fs::exists(tmp_ / "mesh.partial"));
    const ProgramRun score = run_skincap("score --take " + quoted(tmp_ / "take") + " --recon " +
                                         quoted(out) + " --max-rmse 0.3 --min-coverage 0.95");
    EXPECT_EQ(score.exit_code, 0) << score.output;
    EXPECT_NE(score.output.find("identity errors: 0 vertex-frames"), std::string::npos)
        << score.output;
    {
        // The misses: a CSV with its header and one row per corner-frame the report counts.
        const ProgramRun m = run_skincap("score --take " + quoted(tmp_ / "take") + " --recon " +
                                         quoted(out) + " --misses " + quoted(tmp_ / "misses.csv"));
        EXPECT_EQ(m.exit_code, 0) << m.output;
        std::ifstream csv(tmp_ / "misses.csv");
        std::string line;
        ASSERT_TRUE(std::getline(csv, line));
        EXPECT_EQ(line, "frame,u,v,angle_deg,state");
        size_t rows = 0;
        while (std::getline(csv, line))
            ++rows;
        EXPECT_NE(m.output.find("misses: " + std::to_string(rows) + " corner-frames"),
                  std::string::npos)
            << m.output;
        // A misses file that cannot be written is an error that names it.
        const ProgramRun bad =
            run_skincap("score --take " + quoted(tmp_ / "take") + " --recon " + quoted(out) +
                        " --misses " + quoted(tmp_ / "no-such-dir" / "misses.csv"));
        EXPECT_NE(bad.exit_code, 0);
        EXPECT_NE(bad.output.find("no-such-dir"), std::string::npos) << bad.output;
    }
    // A saved rest model resumes without frame 0's detection.
    const ProgramRun resumed =
        run_skincap("reconstruct --take " + quoted(tmp_ / "take") + " --out " +
                    quoted(tmp_ / "mesh2") + " --rest-model " + quoted(out / "rest_model.yml"));
    EXPECT_EQ(resumed.exit_code, 0) << resumed.output;
    // An existing output is not overwritten without --force.
    const ProgramRun again =
        run_skincap("reconstruct --take " + quoted(tmp_ / "take") + " --out " + quoted(out));
    EXPECT_NE(again.exit_code, 0);
    EXPECT_NE(again.output.find("exists"), std::string::npos) << again.output;
}

TEST_F(ReconstructCommand, CorruptFrameMidTakeFailsAndNamesIt) {
    const fs::path bad = tmp_ / "take-corrupt";
    fs::copy(tmp_ / "take", bad, fs::copy_options::recursive);
    std::ofstream(bad / "right" / "000005.png", std::ios::binary | std::ios::trunc) << "not a png";
    const fs::path out = tmp_ / "mesh-corrupt";
    const ProgramRun run =
        run_skincap("reconstruct --take " + quoted(bad) + " --out " + quoted(out));
    EXPECT_NE(run.exit_code, 0);
    EXPECT_NE(run.output.find("frame 5"), std::string::npos) << run.output;
    EXPECT_NE(run.output.find("000005.png"), std::string::npos) << run.output;
    EXPECT_FALSE(fs::exists(out)) << "a half-written result must not be presented as one";
}

TEST_F(ReconstructCommand, RestPoseWithoutFabricFails) {
    auto reader = skincap::core::TakeReader::open(tmp_ / "take");
    ASSERT_TRUE(reader.ok());
    const auto& calib = (*reader)->calibration();
    const fs::path blank = tmp_ / "take-blank";
    auto w = skincap::core::TakeWriter::create(blank, calib, (*reader)->fabric());
    ASSERT_TRUE(w.ok());
    const cv::Mat grey(calib.image_size, CV_8UC1, cv::Scalar(120));
    for (uint64_t i = 0; i < 2; ++i) {
        skincap::core::PairMeta m;
        m.index = i;
        ASSERT_TRUE((*w)->write_frame(m, grey, grey).ok());
    }
    ASSERT_TRUE((*w)->finish().ok());
    const ProgramRun run =
        run_skincap("reconstruct --take " + quoted(blank) + " --out " + quoted(tmp_ / "m"));
    EXPECT_NE(run.exit_code, 0);
    EXPECT_NE(run.output.find("no fabric"), std::string::npos) << run.output;
    EXPECT_FALSE(fs::exists(tmp_ / "m"));
    const ProgramRun missing =
        run_skincap("reconstruct --take " + quoted(tmp_ / "nope") + " --out " + quoted(tmp_ / "m"));
    EXPECT_NE(missing.exit_code, 0);
    EXPECT_NE(missing.output.find("nope"), std::string::npos) << missing.output;
}

// A number out of range is refused at parsing, before any take is read, with the option, the
// bound and the value (CLI11's own checks printed DBL_MAX written out in full as the bound).
TEST(ReconstructOptions, OutOfRangeNumbersAreRefusedPlainly) {
    struct Case {
        std::string args, message;
    };
    const Case cases[] = {
        {"--state0-max-error -1", "--state0-max-error: must be a number >= 0 [mm], got '-1'"},
        {"--validity-c 0", "--validity-c: must be a number > 0, got '0'"},
        {"--frames -3", "--frames: must be a number >= 0, got '-3'"},
        {"--validity-c abc", "--validity-c: must be a number > 0, got 'abc'"},
    };
    for (const Case& c : cases) {
        const ProgramRun run = run_skincap("reconstruct --take nowhere --out nowhere " + c.args);
        EXPECT_NE(run.exit_code, 0) << c.args << "\n" << run.output;
        EXPECT_NE(run.output.find(c.message), std::string::npos) << c.args << "\n" << run.output;
        EXPECT_EQ(run.output.find("17976931348623157"), std::string::npos) << run.output;
    }
}

}  // namespace
