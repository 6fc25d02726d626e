// SPDX-License-Identifier: Apache-2.0
// `skincap recv`: the workstation end of the stream. Binds (or joins a multicast group),
// reassembles mesh frames under loss (net::StreamReceiver over net::Decoder), writes every frame as
// a PLY file in the format of `skincap reconstruct`, records the raw datagrams if asked, shows a
// status line on a terminal, and writes a JSON summary at the end: after --frames, --seconds,
// SIGINT or SIGTERM.
// `--replay FILE` runs a stream recording through the same path instead of a socket.
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "skincap/core/io/file.hpp"
#include "skincap/core/io/ply.hpp"
#include "skincap/net/udp/stream_receiver.hpp"
#include "skincap/net/udp/udp_receiver.hpp"
#include "skincap/net/wire/stream_recording.hpp"

namespace skincap::tools {
namespace {

namespace fs = std::filesystem;

struct RecvArgs {
    std::string listen, replay, out, interface_address, record, summary;
    long long frames = -1;
    double seconds = 0;
    uint32_t stream_id = 0;
    int partial_timeout_ms = 100;
    bool force = false;
};

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_stop_signal(int) {
    g_stop = 1;
}

// SIGINT/SIGTERM end the loop (no SA_RESTART: poll() returns at once with EINTR).
void install_stop_handlers() {
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;
    ::sigaction(SIGINT, &sa, nullptr);
    ::sigaction(SIGTERM, &sa, nullptr);
}

std::string frame_file(uint64_t i) {
    char b[64];
    std::snprintf(b, sizeof b, "frame_%06llu.ply", (unsigned long long)i);
    return b;
}

double ms(int64_t ns) {
    return double(ns) / 1e6;
}

// Writes frames and keeps the figures of the summary and the status line.
class FrameSink {
  public:
    FrameSink(fs::path out, long long limit, bool tty)
        : out_(std::move(out)), limit_(limit), tty_(tty) {}

    bool full() const { return limit_ >= 0 && written_ >= uint64_t(limit_); }

    void write(const net::ReceivedFrame& r) {
        if (full())
            return;
        const net::DecodedFrame& f = r.frame;
        if (auto s = core::write_ply(out_ / frame_file(f.frame_id), f.mesh); !s)
            throw std::runtime_error(s.error().message);
        ++written_;
        (f.complete() ? complete_ : partial_)++;
        if (r.latency_ns) {
            latencies_.push_back(*r.latency_ns);
            last_latency_ns_ = *r.latency_ns;
        }
    }

    // Redraws the status line (terminal only) at most 4 times a second.
    void status(const net::StreamReceiver& sr, int64_t now_ns, bool force = false) {
        if (!tty_ || (!force && now_ns - last_status_ns_ < 250'000'000))
            return;
        const double dt = double(now_ns - last_status_ns_) / 1e9;
        const double fps =
            last_status_ns_ == 0 || dt <= 0 ? 0 : double(written_ - last_written_) / dt;
        last_status_ns_ = now_ns;
        last_written_ = written_;
        const auto& c = sr.decoder_counters();
        const uint64_t seen = c.frames_complete + c.frames_partial + c.frames_lost;
        const double loss = seen == 0 ? 0 : 100.0 * double(seen - c.frames_complete) / double(seen);
        std::fprintf(stderr,
                     "\rrecv %llu frames  %.1f fps  %llu partial %llu lost (%.1f %% incomplete)  "
                     "latency %.2f ms  %llu datagrams\033[K",
                     (unsigned long long)written_, fps, (unsigned long long)c.frames_partial,
                     (unsigned long long)c.frames_lost, loss, ms(last_latency_ns_),
                     (unsigned long long)sr.counters().datagrams);
        std::fflush(stderr);
        drawn_ = true;
    }
    // Moves off the status line before another message.
    void clear_line() {
        if (drawn_)
            std::fprintf(stderr, "\r\033[K");
    }
    void finish_line() {
        if (drawn_)
            std::fprintf(stderr, "\n");
        drawn_ = false;
    }

    uint64_t written() const { return written_; }
    uint64_t complete() const { return complete_; }
    uint64_t partial() const { return partial_; }
    std::vector<int64_t>& latencies() { return latencies_; }

  private:
    fs::path out_;
    long long limit_;
    bool tty_;
    bool drawn_ = false;
    uint64_t written_ = 0, complete_ = 0, partial_ = 0, last_written_ = 0;
    int64_t last_status_ns_ = 0, last_latency_ns_ = 0;
    std::vector<int64_t> latencies_;
};

nlohmann::json summary_json(const RecvArgs& a, const net::StreamReceiver& sr, FrameSink& sink,
                            const net::StreamRecorder* rec,
                            const net::RecordingReadCounters* replayed, double seconds,
                            const char* ended_by) {
    const auto& c = sr.decoder_counters();
    nlohmann::json j;
    j["source"] = a.replay.empty() ? "udp " + a.listen : "replay " + a.replay;
    j["ended_by"] = ended_by;
    j["seconds"] = seconds;
    j["stream_id"] = sr.stream_id();
    if (const auto& an = sr.last_announce())
        j["announce"] = {{"box_name", an->box_name},
                         {"frame_rate_hz", double(an->frame_rate_mhz) / 1000.0},
                         {"vertex_count", an->vertex_count},
                         {"keyframe_interval", an->keyframe_interval},
                         {"last_frame_id", an->last_frame_id}};
    j["frames"] = {{"written", sink.written()},          {"written_complete", sink.complete()},
                   {"written_partial", sink.partial()},  {"complete", c.frames_complete},
                   {"partial", c.frames_partial},        {"lost", c.frames_lost},
                   {"no_topology", c.frames_no_topology}};
    j["fragments_lost"] = c.fragments_lost;
    j["vertices_lost"] = c.vertices_lost;
    j["datagrams"] = {{"received", sr.counters().datagrams},
                      {"accepted", c.datagrams_ok},
                      {"announces", c.announces},
                      {"duplicates", c.duplicates},
                      {"late", c.late},
                      {"truncated", c.truncated},
                      {"bad_magic", c.bad_magic},
                      {"bad_version", c.bad_version},
                      {"bad_checksum", c.bad_checksum},
                      {"foreign_stream", c.foreign_stream},
                      {"malformed", c.malformed}};
    j["bytes"] = sr.counters().bytes;
    auto& lat = sink.latencies();
    nlohmann::json l = {{"samples", lat.size()}};
    if (!lat.empty()) {
        double sum = 0;
        for (int64_t x : lat)
            sum += double(x);
        l["mean"] = sum / double(lat.size()) / 1e6;
        l["p50"] = ms(net::percentile(lat, 50));
        l["p90"] = ms(net::percentile(lat, 90));
        l["p99"] = ms(net::percentile(lat, 99));
        l["min"] = ms(lat.front());  // sorted by percentile()
        l["max"] = ms(lat.back());
    }
    j["latency_ms"] = l;
    // receive - capture - offset; offset = min(receive - transmit): see net/clock_offset.hpp.
    if (auto off = sr.clock_offset().offset_ns())
        j["clock_offset_ns"] = *off;
    else
        j["clock_offset_ns"] = nullptr;
    j["receive_clock"] = "CLOCK_MONOTONIC";
    if (rec != nullptr)
        j["recording"] = {{"file", rec->path().string()},
                          {"records", rec->counters().records},
                          {"bytes", rec->counters().bytes},
                          {"write_failures", rec->counters().write_failures}};
    if (replayed != nullptr)
        j["replay"] = {{"records", replayed->records},
                       {"corrupt_records", replayed->corrupt_records},
                       {"skipped_bytes", replayed->skipped_bytes},
                       {"torn_tail_bytes", replayed->torn_tail_bytes}};
    return j;
}

void write_text_atomically(const fs::path& file, const std::string& text) {
    if (auto st = core::write_file_atomically(file, text); !st)
        throw std::runtime_error(st.error().message);
}

int run(const RecvArgs& a) {
    if (a.listen.empty() == a.replay.empty())
        throw std::runtime_error("give one of --listen ADDR:PORT or --replay FILE");
    if (!a.replay.empty() && !a.record.empty())
        throw std::runtime_error("--record is for --listen (a replay is already recorded)");

    // The socket (or the recording) first: a port in use or a bad file leaves no output behind.
    std::unique_ptr<net::UdpReceiver> rx;
    std::unique_ptr<net::StreamRecordingReader> replay;
    if (!a.listen.empty()) {
        net::ReceiverOptions ro;
        ro.listen = a.listen;
        ro.interface_address = a.interface_address;
        auto r = net::UdpReceiver::open(ro);
        if (!r)
            throw std::runtime_error(r.error().message);
        rx = std::move(*r);
    } else {
        auto r = net::StreamRecordingReader::open(a.replay);
        if (!r)
            throw std::runtime_error(r.error().message);
        replay = std::move(*r);
    }

    const fs::path out = a.out;
    if (fs::exists(out)) {
        if (!a.force)
            throw std::runtime_error("--out " + out.string() + " exists (use --force)");
        fs::remove_all(out);
    }
    fs::create_directories(out);
    const fs::path summary_file = a.summary.empty() ? out / "summary.json" : fs::path(a.summary);

    std::unique_ptr<net::StreamRecorder> recorder;
    if (!a.record.empty()) {
        auto r = net::StreamRecorder::open(a.record);
        if (!r)
            throw std::runtime_error(r.error().message);
        recorder = std::move(*r);
    }

    const bool tty = ::isatty(STDERR_FILENO) == 1;
    FrameSink sink(out, a.frames, tty);
    net::StreamReceiverOptions so;
    so.decoder.stream_id = a.stream_id;
    so.decoder.partial_timeout_ns = int64_t(a.partial_timeout_ms) * 1'000'000;
    net::StreamReceiver sr(so, [&](const std::string& line) {
        sink.clear_line();
        std::fprintf(stderr, "recv: %s\n", line.c_str());
    });
    sr.set_recorder(recorder.get());
    auto drain = [&] {
        while (!sink.full()) {
            auto f = sr.pop_frame();
            if (!f)
                break;
            sink.write(*f);
        }
    };

    install_stop_handlers();
    const int64_t start_ns = net::UdpReceiver::now_ns();
    const int64_t end_ns = a.seconds > 0 ? start_ns + int64_t(a.seconds * 1e9) : INT64_MAX;
    const char* ended_by = "end of stream";
    if (rx) {
        const auto ep = rx->local_endpoint();
        std::fprintf(stderr, "recv: listening on %s:%u%s, frames to %s\n",
                     ep.address().to_string().c_str(), unsigned(ep.port()),
                     rx->multicast() ? " (multicast group joined)" : "", out.string().c_str());
        std::fflush(stderr);
        const auto push = [&](std::span<const uint8_t> d, int64_t t) { sr.push(d, t); };
        for (;;) {
            if (g_stop != 0) {
                // What already arrived is part of the take: drain the socket, then stop.
                while (!sink.full() && rx->poll(0, push) > 0)
                    drain();
                ended_by = "signal";
                break;
            }
            if (sink.full()) {
                ended_by = "--frames";
                break;
            }
            const int64_t now = net::UdpReceiver::now_ns();
            if (now >= end_ns) {
                ended_by = "--seconds";
                break;
            }
            rx->poll(std::min<int64_t>(50'000'000, end_ns - now), push);
            drain();
            sink.status(sr, net::UdpReceiver::now_ns());
        }
    } else {
        net::RecordedDatagram d;
        while (!sink.full() && g_stop == 0 && replay->next(d)) {
            sr.push(d.bytes, d.receive_ns);
            drain();
        }
        ended_by = g_stop != 0 ? "signal" : sink.full() ? "--frames" : "end of recording";
    }
    // Frames still waiting for fragments come out partial (if --frames leaves room).
    sr.flush();
    drain();
    sink.status(sr, net::UdpReceiver::now_ns(), true);
    sink.finish_line();

    const double seconds = double(net::UdpReceiver::now_ns() - start_ns) / 1e9;
    const nlohmann::json j = summary_json(
        a, sr, sink, recorder.get(), replay ? &replay->counters() : nullptr, seconds, ended_by);
    write_text_atomically(summary_file, j.dump(2) + "\n");
    const auto& c = sr.decoder_counters();
    std::printf(
        "received %llu frames (%llu complete, %llu partial; %llu lost) from stream %u in %.1f s, "
        "%llu datagrams (%llu rejected), ended by %s\n",
        (unsigned long long)sink.written(), (unsigned long long)sink.complete(),
        (unsigned long long)sink.partial(), (unsigned long long)c.frames_lost, sr.stream_id(),
        seconds, (unsigned long long)sr.counters().datagrams,
        (unsigned long long)(sr.counters().datagrams - c.datagrams_ok), ended_by);
    if (j["latency_ms"].contains("p50"))
        std::printf("latency: p50 %.3f ms, p99 %.3f ms (clock offset %lld ns)\n",
                    j["latency_ms"]["p50"].get<double>(), j["latency_ms"]["p99"].get<double>(),
                    (long long)j["clock_offset_ns"].get<int64_t>());
    std::printf("mesh frames: %s\nsummary: %s\n", fs::absolute(out).string().c_str(),
                fs::absolute(summary_file).string().c_str());
    return 0;
}

}  // namespace

Command register_recv(CLI::App& app) {
    auto args = std::make_shared<RecvArgs>();
    CLI::App* sub = app.add_subcommand(
        "recv", "Receive a box's mesh stream over UDP into PLY frames (and a raw recording)");
    sub->add_option("--listen", args->listen,
                    "ADDR:PORT to bind (0.0.0.0:PORT for any), or an IPv4 multicast group to join");
    sub->add_option("--replay", args->replay,
                    "Read a stream recording (--record) instead of a socket");
    sub->add_option("--out", args->out, "Output folder for frame_NNNNNN.ply and summary.json")
        ->required();
    sub->add_option("--frames", args->frames, "Stop after N frames written")
        ->check(number_above_zero(true, ""));
    sub->add_option("--seconds", args->seconds, "Stop after S seconds")
        ->check(number_above_zero(false, " [s]"));
    sub->add_option("--interface", args->interface_address,
                    "Multicast: IPv4 address of the interface to join the group on");
    sub->add_option("--record", args->record,
                    "Append the raw datagrams to this stream recording (docs/stream-recording.md)");
    sub->add_option("--summary", args->summary, "JSON summary file (default OUT/summary.json)");
    sub->add_option("--stream-id", args->stream_id,
                    "Accept only this stream (default: the first one heard)");
    sub->add_option("--partial-timeout-ms", args->partial_timeout_ms,
                    "Give up waiting for a frame's missing fragments after this long")
        ->check(CLI::Range(1, 60000));
    sub->add_flag("--force", args->force, "Replace an existing output folder");
    return {sub, [args] { return run(*args); }};
}

}  // namespace skincap::tools
