// SPDX-License-Identifier: Apache-2.0
// `skincap stream`: replays a reconstructed sequence (PLY mesh frames, e.g. from `skincap
// reconstruct`) over UDP through the box's own publisher (net::MeshPublisher), at a fixed rate, so
// the workstation side can be developed and tested without a box.
// Frame indices, positions, states and topology come from the files; capture times are those of
// the replay (the publisher's clock at each frame's slot), so latency figures at the receiver are
// those of the replayed stream, as on a box.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "progress.hpp"
#include "skincap/core/io/ply.hpp"
#include "skincap/net/udp/udp_publisher.hpp"

namespace skincap::tools {
namespace {

namespace fs = std::filesystem;

struct StreamArgs {
    std::string in, to, interface_address, box_name = "skincap-stream";
    double rate_hz = 60.0;
    int ttl = 1;
    bool no_loopback = false;
    uint32_t stream_id = 0;
    uint32_t keyframe_interval = 60;
    size_t max_payload = net::kDefaultMaxPayloadBytes;
    long long frames = -1;
};

int64_t steady_ns() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

// frame_NNNNNN.ply files of a folder, in name order (the frame order of `skincap reconstruct`).
std::vector<fs::path> list_frames(const fs::path& dir) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        throw std::runtime_error("--in " + dir.string() + ": not a folder");
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir)) {
        const std::string name = e.path().filename().string();
        if (e.is_regular_file() && name.rfind("frame_", 0) == 0 && e.path().extension() == ".ply")
            files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    if (files.empty())
        throw std::runtime_error("--in " + dir.string() + ": no frame_NNNNNN.ply files");
    return files;
}

int run(const StreamArgs& a) {
    std::vector<fs::path> files = list_frames(a.in);
    if (a.frames >= 0 && size_t(a.frames) < files.size())
        files.resize(size_t(a.frames));

    net::MeshPublisherOptions o;
    o.transport.destination = a.to;
    o.transport.interface_address = a.interface_address;
    o.transport.multicast_ttl = a.ttl;
    o.transport.multicast_loopback = !a.no_loopback;
    o.encoder.stream_id = a.stream_id;
    o.encoder.keyframe_interval = a.keyframe_interval;
    o.encoder.max_payload_bytes = a.max_payload;
    o.box_name = a.box_name;
    o.frame_rate_mhz = uint32_t(a.rate_hz * 1000.0 + 0.5);
    auto pub = net::MeshPublisher::open(o, steady_ns);
    if (!pub)
        throw std::runtime_error(pub.error().message);
    net::MeshPublisher& p = **pub;
    std::fprintf(stderr, "streaming %zu frames of %s to %s at %.1f Hz (stream %u)\n", files.size(),
                 a.in.c_str(), a.to.c_str(), a.rate_hz, p.stream_id());
    p.send_announce();

    const int64_t period_ns = int64_t(1e9 / a.rate_hz);
    const int64_t t0 = steady_ns() + period_ns;
    // One object while the grid (and its period) is the same.
    std::shared_ptr<const core::MeshTopology> topology;
    Progress progress("stream", files.size());
    for (size_t i = 0; i < files.size(); ++i) {
        auto mesh = core::read_ply(files[i]);
        if (!mesh)
            throw std::runtime_error(mesh.error().message);
        if (topology && topology->grid_uv == mesh->topology->grid_uv &&
            topology->period == mesh->topology->period)
            mesh->topology = topology;
        topology = mesh->topology;
        const int64_t slot = t0 + int64_t(i) * period_ns;
        // Sleep to the slot, sending the keep-alive announce meanwhile if it falls due.
        for (int64_t now = steady_ns(); now < slot; now = steady_ns()) {
            p.poll_announce(now);
            std::this_thread::sleep_for(
                std::chrono::nanoseconds(std::min<int64_t>(slot - now, 100'000'000)));
        }
        mesh->capture_ns = steady_ns();
        const uint64_t before = p.counters().encode_failures;
        p.publish(*mesh);
        if (p.counters().encode_failures != before)
            throw std::runtime_error(files[i].string() +
                                     ": cannot be sent: " + p.counters().last_error);
        const auto c = p.counters();
        progress.update(i + 1, std::to_string(c.datagrams_sent) + " datagrams, " +
                                   std::to_string(c.frames_dropped) + " frames dropped");
    }
    p.send_announce();  // the last frame id, for a receiver that missed it
    progress.finish();
    const auto c = p.counters();
    std::printf(
        "streamed %llu frames (%llu dropped) to %s: %llu datagrams, %llu bytes, %llu send "
        "failures, %llu announces\n",
        (unsigned long long)c.frames_sent, (unsigned long long)c.frames_dropped, a.to.c_str(),
        (unsigned long long)c.datagrams_sent, (unsigned long long)c.bytes_sent,
        (unsigned long long)c.send_failures, (unsigned long long)c.announces_sent);
    if (c.send_failures > 0)
        std::printf("last send failure: %s\n", c.last_error.c_str());
    return 0;
}

}  // namespace

Command register_stream(CLI::App& app) {
    auto args = std::make_shared<StreamArgs>();
    CLI::App* sub = app.add_subcommand(
        "stream", "Replay PLY mesh frames over UDP through the box's publisher (a box stand-in)");
    sub->add_option("--in", args->in, "Folder of frame_NNNNNN.ply (skincap reconstruct's --out)")
        ->required();
    sub->add_option("--to", args->to, "Destination ADDR:PORT (unicast, or an IPv4 multicast group)")
        ->required();
    sub->add_option("--rate", args->rate_hz, "Frames per second")->check(CLI::Range(0.1, 10000.0));
    sub->add_option("--interface", args->interface_address,
                    "Multicast: IPv4 address of the outbound interface");
    sub->add_option("--ttl", args->ttl, "Multicast TTL (hops)")->check(CLI::Range(0, 255));
    sub->add_flag("--no-loopback", args->no_loopback,
                  "Multicast: do not deliver to receivers on this host");
    sub->add_option("--stream-id", args->stream_id, "Stream id (default: random, non-zero)");
    sub->add_option("--keyframe-interval", args->keyframe_interval, "A keyframe every N frames")
        ->check(CLI::Range(1u, 65535u));
    sub->add_option("--max-payload", args->max_payload, "Largest datagram (UDP payload) [bytes]")
        ->check(CLI::Range(net::kMinMaxPayloadBytes, net::kMaxPayloadBytesLimit));
    sub->add_option("--box-name", args->box_name, "Name in the announce packets");
    sub->add_option("--frames", args->frames, "Only the first N frames")
        ->check(number_above_zero(true, ""));
    return {sub, [args] { return run(*args); }};
}

}  // namespace skincap::tools
