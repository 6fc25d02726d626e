// SPDX-License-Identifier: Apache-2.0
#include "skincap/firmware/controller.hpp"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <variant>

#include <spdlog/spdlog.h>

#include "skincap/firmware/take_name.hpp"

namespace skincap::firmware {
namespace {

namespace fs = std::filesystem;
using hal::panel::LedPattern;
using net::control::Reply;
using nlohmann::json;

// The status's health: the fields of the health table marked for it.
json health_json(const Health& h) {
    json out = json::object();
    for (const auto& f : health_fields())
        if (f.in_status)
            std::visit([&](auto v) { out[f.key] = v; }, f.get(h));
    return out;
}

// Files of a take, relative to its folder, in a stable order.
std::vector<std::pair<std::string, uint64_t>> list_files(const fs::path& dir) {
    std::vector<std::pair<std::string, uint64_t>> out;
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(dir, ec);
         !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
        if (!it->is_regular_file(ec))
            continue;
        out.emplace_back(fs::relative(it->path(), dir, ec).generic_string(), it->file_size(ec));
    }
    std::sort(out.begin(), out.end());
    return out;
}

}  // namespace

Controller::Controller(Pipeline& pipeline, const DaemonConfig& config)
    : pipeline_(pipeline), cfg_(config) {
    worker_ = std::thread([this] { worker_loop(); });
}

Controller::~Controller() {
    presses_.close();
    if (worker_.joinable())
        worker_.join();
}

json Controller::state_json() const {
    const Health h = pipeline_.health();
    json rest = nullptr;
    if (h.rest.vertices > 0)
        rest = json{{"vertices", h.rest.vertices},
                    {"mu_mm", h.rest.mu_mm},
                    {"sigma_mm", h.rest.sigma_mm},
                    {"from_state", h.rest.from_state},
                    {"tracking_from_state", h.rest.tracking_from_state}};
    json s{{"mode", h.state},
           {"take", h.take},
           {"take_record", h.take_record},
           {"take_stream", h.take_stream},
           {"stream", h.stream.destination},
           {"streaming", h.stream.streaming},
           {"rest", rest},
           {"led", hal::panel::led_pattern_name(led_pattern())},
           {"health", health_json(h)}};
    return s;
}

Reply Controller::refuse(const std::string& why) const {
    Reply r;
    r.ok = false;
    r.error = why;
    r.body["state"] = state_json();
    {
        std::lock_guard<std::mutex> lock(mu_);
        ++counters_.refused;
    }
    return r;
}

Reply Controller::done(json body) const {
    Reply r;
    r.body = std::move(body);
    r.body["state"] = state_json();
    return r;
}

Reply Controller::handle(const net::control::Request& req) {
    {
        std::lock_guard<std::mutex> lock(mu_);
        ++counters_.commands;
    }
    const json& a = req.args;
    const std::string& c = req.command;
    spdlog::info("control: {} {}", c, a.empty() ? std::string() : a.dump());
    if (c == "status")
        return done();
    if (c == "rest")
        return rest(a);
    if (c == "start")
        return start(a);
    if (c == "stop") {
        const std::string take = pipeline_.health().take;
        if (auto st = pipeline_.stop_take(); !st)
            return refuse(st.error().message);
        return done(json{{"result", {{"stopped", take}}}});
    }
    if (c == "stream") {
        if (!a.contains("destination") || !a["destination"].is_string())
            return refuse("stream: args.destination (\"ADDR:PORT\") is missing");
        const std::string d = a["destination"];
        const auto colon = d.rfind(':');
        if (colon == std::string::npos || colon == 0 || colon + 1 == d.size() ||
            d.find_first_not_of("0123456789", colon + 1) != std::string::npos ||
            d.size() - colon - 1 > 5 || std::stoi(d.substr(colon + 1)) < 1 ||
            std::stoi(d.substr(colon + 1)) > 65535)
            return refuse("stream: destination must be ADDR:PORT, got '" + d + "'");
        if (auto st = pipeline_.set_stream_destination(d); !st)
            return refuse(st.error().message);
        return done();
    }
    if (c == "takes")
        return takes();
    if (c == "files")
        return files(a);
    if (c == "fetch")
        return fetch(a);
    return refuse("unknown command '" + c +
                  "' (status, rest, start, stop, stream, takes, files, fetch)");
}

Reply Controller::rest(const json& a) {
    double countdown_s = 0;
    if (a.contains("countdown_s")) {
        if (!a["countdown_s"].is_number() || a["countdown_s"].get<double>() < 0 ||
            a["countdown_s"].get<double>() > 30)
            return refuse("rest: countdown_s must be a number of seconds in [0, 30]");
        countdown_s = a["countdown_s"].get<double>();
    }
    auto out = pipeline_.capture_rest(int64_t(countdown_s * 1e9));
    if (!out)
        return refuse("rest pose not captured: " + out.error().message);
    if (!out->ok) {
        rest_failed_ = true;
        Reply r = refuse("rest pose not captured: " + out->reason + " (" + out->message + ")");
        r.body["result"] = json{{"reason", out->reason}, {"message", out->message}};
        return r;
    }
    return done(json{{"result",
                      {{"vertices", out->vertices},
                       {"rows", out->rows},
                       {"cols", out->cols},
                       {"mu_mm", out->mu_mm},
                       {"sigma_mm", out->sigma_mm}}}});
}

Reply Controller::start(const json& a) {
    if (!a.contains("name") || !a["name"].is_string())
        return refuse("start: args.name (the take's name) is missing");
    bool record = true, stream = true;
    for (auto [key, flag] :
         {std::pair<const char*, bool*>{"record", &record}, {"stream", &stream}}) {
        if (a.contains(key)) {
            if (!a[key].is_boolean())
                return refuse(std::string("start: ") + key + " must be true or false");
            *flag = a[key].get<bool>();
        }
    }
    if (auto st = pipeline_.start_take(a["name"].get<std::string>(), record, stream); !st)
        return refuse(st.error().message);
    return done();
}

Result<fs::path> Controller::take_dir(const json& a) const {
    if (!a.contains("name") || !a["name"].is_string())
        return make_error(Errc::invalid_argument, "args.name (the take's name) is missing");
    const std::string name = a["name"];
    if (!valid_take_name(name))
        return make_error(Errc::invalid_argument, "'" + name + "' is not a take name");
    if (cfg_.record_dir.empty())
        return make_error(Errc::not_found, "record_dir is not configured: this box has no takes");
    const Health h = pipeline_.health();
    if (h.take == name && h.take_record)
        return make_error(Errc::unavailable,
                          "take '" + name + "' is being recorded: stop it first");
    const fs::path dir = cfg_.record_dir / name;
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        return make_error(Errc::not_found, "no take '" + name + "' on the box");
    return dir;
}

Reply Controller::takes() const {
    if (cfg_.record_dir.empty())
        return done(json{{"takes", json::array()}});
    std::vector<json> list;
    std::error_code ec;
    for (auto it = fs::directory_iterator(cfg_.record_dir, ec);
         !ec && it != fs::directory_iterator(); it.increment(ec)) {
        if (!it->is_directory(ec))
            continue;
        std::string name = it->path().filename().string();
        bool complete = true;
        if (name.size() > 8 && name.ends_with(".partial")) {
            complete = false;
            name.resize(name.size() - 8);
        }
        if (!valid_take_name(name))
            continue;
        uint64_t bytes = 0, frames = 0;
        for (const auto& [file, size] : list_files(it->path())) {
            bytes += size;
            frames += file.starts_with("left/");
        }
        list.push_back(
            json{{"name", name}, {"frames", frames}, {"bytes", bytes}, {"complete", complete}});
    }
    std::sort(list.begin(), list.end(),
              [](const json& x, const json& y) { return x["name"] < y["name"]; });
    return done(json{{"takes", list}});
}

Reply Controller::files(const json& a) const {
    auto dir = take_dir(a);
    if (!dir)
        return refuse("files: " + dir.error().message);
    json list = json::array();
    for (const auto& [file, size] : list_files(*dir))
        list.push_back(json{{"path", file}, {"size", size}});
    return done(json{{"files", list}});
}

Reply Controller::fetch(const json& a) const {
    auto dir = take_dir(a);
    if (!dir)
        return refuse("fetch: " + dir.error().message);
    if (!a.contains("file") || !a["file"].is_string())
        return refuse("fetch: args.file is missing");
    const std::string file = a["file"];
    uint64_t offset = 0, length = net::control::kMaxReplyDataBytes;
    if (a.contains("offset")) {
        if (!a["offset"].is_number_integer() || a["offset"].get<int64_t>() < 0)
            return refuse("fetch: offset must be a non-negative integer");
        offset = a["offset"].get<uint64_t>();
    }
    if (a.contains("length")) {
        if (!a["length"].is_number_integer() || a["length"].get<int64_t>() < 1 ||
            a["length"].get<int64_t>() > int64_t(net::control::kMaxReplyDataBytes))
            return refuse("fetch: length must be 1 .. 1048576");
        length = a["length"].get<uint64_t>();
    }
    // Only a file that `files` lists: no "..", no absolute path, no link out of the take.
    uint64_t size = 0;
    bool listed = false;
    for (const auto& [f, s] : list_files(*dir))
        if (f == file) {
            listed = true;
            size = s;
        }
    if (!listed)
        return refuse("fetch: take '" + a["name"].get<std::string>() + "' has no file '" + file +
                      "'");
    if (offset > size)
        return refuse("fetch: offset " + std::to_string(offset) + " is past the end (" +
                      std::to_string(size) + " bytes)");
    std::ifstream in(*dir / file, std::ios::binary);
    Reply r;
    r.data.resize(size_t(std::min<uint64_t>(length, size - offset)));
    in.seekg(std::streamoff(offset));
    in.read(reinterpret_cast<char*>(r.data.data()), std::streamsize(r.data.size()));
    if (!in)
        return refuse("fetch: " + file + ": read failed");
    r.body = json{{"size", size}, {"offset", offset}, {"eof", offset + r.data.size() == size}};
    r.body["state"] = state_json();
    return r;
}

void Controller::on_press(hal::panel::Press press) {
    {
        std::lock_guard<std::mutex> lock(mu_);
        (press == hal::panel::Press::short_press ? counters_.short_presses
                                                 : counters_.long_presses)++;
        if (busy_) {
            ++counters_.presses_ignored;
            spdlog::info("button: {} press ignored (the last one's action still runs)",
                         press == hal::panel::Press::short_press ? "short" : "long");
            return;
        }
    }
    presses_.push(press);
}

void Controller::worker_loop() {
    for (;;) {
        auto p = presses_.pop(std::chrono::milliseconds(200));
        if (!p) {
            if (presses_.closed_and_empty())
                return;
            continue;
        }
        busy_ = true;
        if (*p == hal::panel::Press::short_press) {
            spdlog::info("button: short press: capturing the rest pose");
            json args{{"countdown_s", cfg_.panel.rest_countdown_s}};
            const Reply r = rest(args);
            if (!r.ok)
                spdlog::warn("button: {}", r.error);
        } else {
            const Health h = pipeline_.health();
            Status st;
            if (!h.take.empty()) {
                spdlog::info("button: long press: stopping take '{}'", h.take);
                st = pipeline_.stop_take();
            } else {
                const std::string name = "take-" + utc_stamp();
                spdlog::info("button: long press: starting take '{}'", name);
                st = pipeline_.start_take(name, !cfg_.record_dir.empty(), true);
            }
            if (!st) {
                spdlog::warn("button: {}", st.error().message);
                rest_failed_ = true;  // shown as a fault, like a failed rest capture
            }
        }
        busy_ = false;
    }
}

void Controller::set_led(hal::panel::StatusLed* led) {
    std::lock_guard<std::mutex> lock(mu_);
    led_ = led;
    if (led_)
        led_->set(pattern_);
}

void Controller::tick(int64_t now_ns) {
    const Health h = pipeline_.health();
    std::lock_guard<std::mutex> lock(mu_);
    if (last_pair_change_ns_ < 0 || h.capture.paired != last_paired_) {
        last_paired_ = h.capture.paired;
        last_pair_change_ns_ = now_ns;
    }
    if (rest_failed_.exchange(false))
        fault_until_ns_ = now_ns + 3'000'000'000;
    LedPattern p = LedPattern::off;
    const bool running = h.mode != Mode::starting && h.mode != Mode::stopped;
    const bool tracking = h.mode == Mode::tracking || h.mode == Mode::recording;
    if (running && (now_ns < fault_until_ns_ || now_ns - last_pair_change_ns_ > 2'000'000'000 ||
                    (tracking && h.core.lost)))
        p = LedPattern::fault;
    else if (h.mode == Mode::waiting_rest)
        p = LedPattern::waiting;
    else if (h.mode == Mode::recording)
        p = LedPattern::recording;
    else if (h.mode == Mode::tracking)
        p = LedPattern::tracking;
    else if (h.mode == Mode::idle)
        p = LedPattern::idle;
    if (p != pattern_) {
        spdlog::info("led: {}", hal::panel::led_pattern_name(p));
        pattern_ = p;
        if (led_)
            led_->set(p);
    }
}

LedPattern Controller::led_pattern() const {
    std::lock_guard<std::mutex> lock(mu_);
    return pattern_;
}

ControllerCounters Controller::counters() const {
    std::lock_guard<std::mutex> lock(mu_);
    return counters_;
}

}  // namespace skincap::firmware
