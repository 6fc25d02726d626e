// SPDX-License-Identifier: Apache-2.0
// `skincap ctl` as a program against a stand-in box (ctl_test_server: a real ControlServer with a
// scripted handler) on 127.0.0.1: what it prints and its exit codes (0 done, 1 refused, 2 bad
// usage or key, 3 no box), and `fetch` writing byte-identical files and nothing on failure.
#include <signal.h>
#include <stdlib.h>  // mkdtemp, setenv
#include <sys/stat.h>

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <string>

#include <nlohmann/json.hpp>

#include "run_skincap.hpp"

namespace {

namespace fs = std::filesystem;
using skincap::test::Background;
using skincap::test::ProgramRun;
using skincap::test::quoted;
using skincap::test::run_skincap;

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_file(const fs::path& p, const std::string& bytes) {
    fs::create_directories(p.parent_path());
    std::ofstream(p, std::ios::binary) << bytes;
}

class Ctl : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        std::string templ = (fs::temp_directory_path() / "skincap-ctl-XXXXXX").string();
        ASSERT_NE(::mkdtemp(templ.data()), nullptr);
        tmp_ = templ;
        key_ = tmp_ / "control.key";
        ProgramRun k = run_skincap("ctl keygen --out " + quoted(key_));
        ASSERT_EQ(k.exit_code, 0) << k.output;
        // Takes on the "box": one with a file larger than a chunk, a nested one and an empty one.
        std::mt19937 rng(7);
        std::string big(2 * 1024 * 1024 + 12345, '\0');
        for (auto& c : big)
            c = char(rng());
        write_file(tmp_ / "takes" / "arm_01" / "left" / "000000.png", big);
        write_file(tmp_ / "takes" / "arm_01" / "frames.csv", "index,t\n0,0\n");
        write_file(tmp_ / "takes" / "arm_01" / "empty.txt", "");
        write_file(tmp_ / "takes" / "existing" / "take.yml", "name: existing\n");
    }
    static void TearDownTestSuite() { fs::remove_all(tmp_); }

    // The stand-in box; its port.
    int start_box(const std::string& extra = "") {
        box_ = std::make_unique<Background>(
            CTL_SERVER_BIN, quoted(key_) + " " + quoted(tmp_ / "takes") + " " + extra);
        const int port = box_->port();
        EXPECT_NE(port, 0) << box_->output();
        return port;
    }
    void TearDown() override {
        if (box_) {
            box_->signal(SIGTERM);
            box_->wait(10);
        }
    }
    ProgramRun ctl(int port, const std::string& args) {
        return run_skincap("ctl --box 127.0.0.1:" + std::to_string(port) + " --key-file " +
                           quoted(key_) + " " + args);
    }

    static inline fs::path tmp_, key_;
    std::unique_ptr<Background> box_;
};

TEST_F(Ctl, StatusPrintsModeRestAndHealth) {
    const int port = start_box();
    ProgramRun r = ctl(port, "status");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("tracking"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("127.0.0.1:9870"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("812 vertices"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("paired 1200"), std::string::npos) << r.output;
    // --json: the raw reply body.
    r = ctl(port, "--json status");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const auto j = nlohmann::json::parse(r.output, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << r.output;
    EXPECT_EQ(j["state"]["mode"], "tracking");
    // The key from the environment.
    ::setenv("SKINCAP_KEY_FILE", key_.c_str(), 1);
    r = run_skincap("ctl --box 127.0.0.1:" + std::to_string(port) + " status");
    ::unsetenv("SKINCAP_KEY_FILE");
    EXPECT_EQ(r.exit_code, 0) << r.output;
}

TEST_F(Ctl, StartStopAndRefusals) {
    const int port = start_box();
    ProgramRun r = ctl(port, "start existing");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("take 'existing' exists on the box"), std::string::npos) << r.output;
    r = ctl(port, "start arm_02 --no-stream");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("recording"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("arm_02"), std::string::npos) << r.output;
    r = ctl(port, "start arm_03");
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("take 'arm_02' is running: stop it first"), std::string::npos)
        << r.output;
    r = ctl(port, "stop");
    EXPECT_EQ(r.exit_code, 0) << r.output;
    r = ctl(port, "rest --countdown 0");
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("812 vertices (28 rows x 29 cols)"), std::string::npos) << r.output;
    r = ctl(port, "stream 127.0.0.1:5005");
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("127.0.0.1:5005"), std::string::npos) << r.output;
    r = ctl(port, "takes");
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("arm_01"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("existing"), std::string::npos) << r.output;
}

TEST_F(Ctl, NoBoxExits3NamingIt) {
    // A port nobody listens on: the stand-in's, after it ended.
    const int port = start_box();
    box_->signal(SIGTERM);
    ASSERT_EQ(box_->wait(10), 0);
    box_.reset();
    ProgramRun r = ctl(port, "--timeout 2 status");
    EXPECT_EQ(r.exit_code, 3) << r.output;
    EXPECT_NE(r.output.find("127.0.0.1:" + std::to_string(port)), std::string::npos) << r.output;
}

TEST_F(Ctl, WrongKeyExits3) {
    const int port = start_box();
    const fs::path other = tmp_ / "other.key";
    fs::remove(other);
    ASSERT_EQ(run_skincap("ctl keygen --out " + quoted(other)).exit_code, 0);
    ProgramRun r = run_skincap("ctl --box 127.0.0.1:" + std::to_string(port) + " --key-file " +
                               quoted(other) + " status");
    EXPECT_EQ(r.exit_code, 3) << r.output;
    EXPECT_NE(r.output.find("without a reply (wrong key"), std::string::npos) << r.output;
}

TEST_F(Ctl, BadUsageAndKeysExit2) {
    const int port = start_box();
    EXPECT_EQ(ctl(port, "start 'bad/name'").exit_code, 2);
    EXPECT_EQ(ctl(port, "rest --countdown 31").exit_code, 2);
    EXPECT_EQ(ctl(port, "frobnicate").exit_code, 2);
    EXPECT_EQ(ctl(port, "").exit_code, 2);
    ProgramRun r = run_skincap("ctl --key-file " + quoted(key_) + " status");
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("--box"), std::string::npos) << r.output;
    r = run_skincap("ctl --box 127.0.0.1:" + std::to_string(port) + " --key-file " +
                    quoted(tmp_ / "absent.key") + " status");
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("absent.key"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("keygen"), std::string::npos) << r.output;
    const fs::path open_key = tmp_ / "open.key";
    fs::copy_file(key_, open_key, fs::copy_options::overwrite_existing);
    fs::permissions(open_key, fs::perms::owner_read | fs::perms::owner_write |
                                  fs::perms::group_read | fs::perms::others_read);
    r = run_skincap("ctl --box 127.0.0.1:" + std::to_string(port) + " --key-file " +
                    quoted(open_key) + " status");
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("mode 0644"), std::string::npos) << r.output;
    // keygen never overwrites, and writes mode 0600.
    r = run_skincap("ctl keygen --out " + quoted(key_));
    EXPECT_EQ(r.exit_code, 2) << r.output;
    EXPECT_NE(r.output.find("already exists"), std::string::npos) << r.output;
    EXPECT_EQ(fs::status(key_).permissions() & fs::perms::all,
              fs::perms::owner_read | fs::perms::owner_write);
}

TEST_F(Ctl, FetchWritesByteIdenticalFiles) {
    const int port = start_box();
    const fs::path out = tmp_ / "fetched";
    fs::create_directories(out);
    ProgramRun r = ctl(port, "fetch arm_01 --out " + quoted(out));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    for (const char* f : {"left/000000.png", "frames.csv", "empty.txt"}) {
        ASSERT_TRUE(fs::exists(out / "arm_01" / f)) << f;
        EXPECT_EQ(slurp(out / "arm_01" / f), slurp(tmp_ / "takes" / "arm_01" / f)) << f;
    }
    EXPECT_FALSE(fs::exists(out / "arm_01.partial"));
    // Never over an existing folder.
    r = ctl(port, "fetch arm_01 --out " + quoted(out));
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("exists"), std::string::npos) << r.output;
    // A take the box does not have: refused.
    r = ctl(port, "fetch nosuch --out " + quoted(out));
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("no take 'nosuch'"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(out / "nosuch.partial"));
}

TEST_F(Ctl, FailedFetchLeavesNothing) {
    const int port = start_box("4");  // the 4th fetch request: the big file's second chunk
    const fs::path out = tmp_ / "failed";
    fs::create_directories(out);
    ProgramRun r = ctl(port, "fetch arm_01 --out " + quoted(out));
    EXPECT_EQ(r.exit_code, 1) << r.output;
    EXPECT_NE(r.output.find("read failed (scripted)"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(out / "arm_01"));
    EXPECT_FALSE(fs::exists(out / "arm_01.partial"));
    EXPECT_TRUE(fs::is_empty(out));
}

}  // namespace
