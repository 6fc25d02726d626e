// SPDX-License-Identifier: Apache-2.0
// A stand-in box for the tests of `skincap ctl`: a real net::control::ControlServer on
// 127.0.0.1 (ephemeral port, printed as "listening on 127.0.0.1:PORT") with a scripted handler
// that keeps a mode and a take, and serves the takes of a folder as skincapd does
// (docs/control-protocol.md). Ends on SIGTERM or SIGINT.
//   ctl_test_server KEY_FILE TAKES_DIR [FAIL_FETCH_AT]
// FAIL_FETCH_AT n: the n-th fetch request (1-based) is refused, to test an interrupted fetch.
#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "skincap/net/control/control_server.hpp"

namespace {

namespace fs = std::filesystem;
namespace ctl = skincap::net::control;
using nlohmann::json;

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop(int) {
    g_stop = 1;
}

struct Box {
    fs::path takes;
    int fail_fetch_at = 0;
    int fetches = 0;
    std::string mode = "tracking", take, stream = "127.0.0.1:9870";

    json state() const {
        return {{"mode", mode},
                {"take", take},
                {"stream", stream},
                {"streaming", true},
                {"rest", {{"vertices", 812}, {"mu_mm", 6.512}, {"sigma_mm", 0.081}}},
                {"health",
                 {{"paired", 1200},
                  {"unpaired", 3},
                  {"camera_drops", 1},
                  {"tracked", 1199},
                  {"published", 1199},
                  {"latency_p50_ms", 4.25}}}};
    }
    ctl::Reply done(json body = json::object()) const {
        ctl::Reply r;
        r.body = std::move(body);
        r.body["state"] = state();
        return r;
    }
    ctl::Reply refuse(const std::string& why) const {
        ctl::Reply r = done();
        r.ok = false;
        r.error = why;
        return r;
    }
    std::vector<std::pair<std::string, uint64_t>> files_of(const fs::path& dir) const {
        std::vector<std::pair<std::string, uint64_t>> out;
        for (const auto& e : fs::recursive_directory_iterator(dir))
            if (e.is_regular_file())
                out.emplace_back(fs::relative(e.path(), dir).generic_string(), e.file_size());
        std::sort(out.begin(), out.end());
        return out;
    }

    ctl::Reply handle(const ctl::Request& q) {
        const json& a = q.args;
        const std::string name = a.value("name", std::string());
        if (q.command == "status")
            return done();
        if (q.command == "rest")
            return done({{"result",
                          {{"vertices", 812},
                           {"rows", 28},
                           {"cols", 29},
                           {"mu_mm", 6.512},
                           {"sigma_mm", 0.081}}}});
        if (q.command == "start") {
            if (!take.empty())
                return refuse("take '" + take + "' is running: stop it first");
            if (fs::exists(takes / name))
                return refuse("take '" + name + "' exists on the box");
            take = name;
            mode = a.value("record", true) ? "recording" : "tracking";
            return done();
        }
        if (q.command == "stop") {
            take.clear();
            mode = "tracking";
            return done();
        }
        if (q.command == "stream") {
            stream = a.value("destination", std::string());
            return done();
        }
        if (q.command == "takes") {
            json list = json::array();
            for (const auto& e : fs::directory_iterator(takes)) {
                uint64_t bytes = 0;
                for (const auto& [f, s] : files_of(e.path()))
                    bytes += s;
                list.push_back({{"name", e.path().filename().string()},
                                {"frames", 10},
                                {"bytes", bytes},
                                {"complete", true}});
            }
            return done({{"takes", list}});
        }
        if (q.command == "files" || q.command == "fetch") {
            if (name.empty() || !fs::is_directory(takes / name))
                return refuse(q.command + ": no take '" + name + "' on the box");
        }
        if (q.command == "files") {
            json list = json::array();
            for (const auto& [f, s] : files_of(takes / name))
                list.push_back({{"path", f}, {"size", s}});
            return done({{"files", list}});
        }
        if (q.command == "fetch") {
            if (++fetches == fail_fetch_at)
                return refuse("fetch: read failed (scripted)");
            const std::string file = a.value("file", std::string());
            uint64_t size = 0;
            bool listed = false;
            for (const auto& [f, s] : files_of(takes / name))
                if (f == file) {
                    listed = true;
                    size = s;
                }
            const uint64_t offset = a.value("offset", uint64_t(0));
            const uint64_t length = a.value("length", uint64_t(ctl::kMaxReplyDataBytes));
            if (!listed || offset > size || length > ctl::kMaxReplyDataBytes)
                return refuse("fetch: bad file, offset or length");
            ctl::Reply r = done();
            r.data.resize(size_t(std::min(length, size - offset)));
            std::ifstream in(takes / name / file, std::ios::binary);
            in.seekg(std::streamoff(offset));
            in.read(reinterpret_cast<char*>(r.data.data()), std::streamsize(r.data.size()));
            r.body["size"] = size;
            r.body["offset"] = offset;
            r.body["eof"] = offset + r.data.size() == size;
            return r;
        }
        return refuse("unknown command '" + q.command + "'");
    }
};

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: ctl_test_server KEY_FILE TAKES_DIR [FAIL_FETCH_AT]\n");
        return 2;
    }
    auto key = ctl::load_key(argv[1]);
    if (!key) {
        std::fprintf(stderr, "%s\n", key.error().message.c_str());
        return 2;
    }
    Box box;
    box.takes = argv[2];
    box.fail_fetch_at = argc > 3 ? std::atoi(argv[3]) : 0;
    ctl::ControlServerOptions o;
    o.listen_address = "127.0.0.1";
    o.port = 0;
    o.key = *key;
    auto server =
        ctl::ControlServer::open(o, [&box](const ctl::Request& q) { return box.handle(q); });
    if (!server) {
        std::fprintf(stderr, "%s\n", server.error().message.c_str());
        return 1;
    }
    std::signal(SIGTERM, on_stop);
    std::signal(SIGINT, on_stop);
    std::printf("listening on 127.0.0.1:%u\n", unsigned((*server)->port()));
    std::fflush(stdout);
    while (g_stop == 0) {
        if (auto st = (*server)->poll(50'000'000); !st) {
            std::fprintf(stderr, "%s\n", st.error().message.c_str());
            return 1;
        }
    }
    const auto c = (*server)->counters();
    std::printf("requests %llu replies %llu bad_mac %llu\n", (unsigned long long)c.requests,
                (unsigned long long)c.replies, (unsigned long long)c.bad_mac);
    return 0;
}
