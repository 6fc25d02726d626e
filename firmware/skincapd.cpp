// SPDX-License-Identifier: Apache-2.0
// skincapd: the capture daemon. Reads its configuration, builds the pipeline (trigger -> cameras
// -> pairing -> core -> UDP stream, optional raw recording), and talks to systemd: READY=1 once
// capturing, STATUS= with the health line, WATCHDOG=1 from the main loop (which also watches the
// pipeline's progress), STOPPING=1 on SIGTERM/SIGINT, after which it stops within a second.
// With control.key_file it opens the authenticated control channel (docs/control-protocol.md) on
// its own thread; with panel.enabled the button and status LED (README, Hardware).
// Exceptions only from the command line; everything else reports errors as values.
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <variant>

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>
#include <yaml-cpp/yaml.h>
#include <CLI/CLI.hpp>

#include "skincap/core/io/file.hpp"
#include "skincap/firmware/config.hpp"
#include "skincap/firmware/controller.hpp"
#include "skincap/firmware/make_board.hpp"
#include "skincap/firmware/panel_lines.hpp"
#include "skincap/firmware/pipeline.hpp"
#include "skincap/hal/panel/panel.hpp"
#include "skincap/net/control/control_server.hpp"

namespace {

using namespace skincap;

int64_t mono_ns() {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// The final health as YAML (the demo and the tests read it).
bool write_summary(const std::filesystem::path& file, const firmware::Health& h, double seconds,
                   const net::control::ControlCounters& cc,
                   const firmware::ControllerCounters& oc) {
    YAML::Emitter e;
    e << YAML::BeginMap;
    e << YAML::Key << "control" << YAML::Value << YAML::BeginMap;
    e << YAML::Key << "connections" << YAML::Value << cc.connections;
    e << YAML::Key << "refused_connections" << YAML::Value << cc.refused_connections;
    e << YAML::Key << "requests" << YAML::Value << cc.requests;
    e << YAML::Key << "replies" << YAML::Value << cc.replies;
    e << YAML::Key << "oversized" << YAML::Value << cc.oversized;
    e << YAML::Key << "bad_magic" << YAML::Value << cc.bad_magic;
    e << YAML::Key << "bad_mac" << YAML::Value << cc.bad_mac;
    e << YAML::Key << "replayed" << YAML::Value << cc.replayed;
    e << YAML::Key << "malformed" << YAML::Value << cc.malformed;
    e << YAML::Key << "unexpected_kind" << YAML::Value << cc.unexpected_kind;
    e << YAML::Key << "timeouts" << YAML::Value << cc.timeouts;
    e << YAML::Key << "commands" << YAML::Value << oc.commands;
    e << YAML::Key << "refused" << YAML::Value << oc.refused;
    e << YAML::Key << "short_presses" << YAML::Value << oc.short_presses;
    e << YAML::Key << "long_presses" << YAML::Value << oc.long_presses;
    e << YAML::EndMap;
    e << YAML::Key << "seconds" << YAML::Value << seconds;
    for (const auto& f : firmware::health_fields()) {
        e << YAML::Key << f.key << YAML::Value;
        std::visit([&e](auto v) { e << v; }, f.get(h));
    }
    e << YAML::EndMap;
    return core::write_file_atomically(file, std::string(e.c_str()) + "\n").ok();
}

int run(int argc, char** argv) {
    CLI::App app{"skincapd: the skincap capture daemon"};
    std::string config_file, sim_scenario, state_dir, record_dir, stream, summary;
    uint64_t frames = 0;
    app.add_option("--config", config_file, "Configuration file (YAML; firmware/skincapd.yml)");
    app.add_option("--sim", sim_scenario,
                   "Run the sim backends on this scenario (overrides backend)");
    app.add_option("--frames", frames,
                   "Stop after this many trigger pulses (overrides max_frames)");
    app.add_option("--state-dir", state_dir, "Rest model and tracking state (overrides state_dir)");
    app.add_option("--record", record_dir,
                   "Record the raw take below this folder (overrides record_dir)");
    app.add_option("--stream", stream,
                   "Stream destination ADDR:PORT (overrides stream.destination)");
    app.add_option("--summary", summary, "Write the final health here (YAML) on exit");
    CLI11_PARSE(app, argc, argv);

    spdlog::set_pattern("skincapd: %l: %v");
    auto cfg = config_file.empty() ? firmware::parse_config("", "(defaults)")
                                   : firmware::load_config(config_file);
    if (!cfg) {
        spdlog::error("{}", cfg.error().message);
        return 2;
    }
    // Command-line overrides go through the same checks as the file.
    std::string overrides;
    if (!sim_scenario.empty())
        overrides += "backend: sim\nsim: {scenario: '" + sim_scenario + "'}\n";
    if (!stream.empty())
        overrides += "stream: {destination: '" + stream + "'}\n";
    if (!overrides.empty()) {
        auto o = firmware::parse_config(overrides, "command line");
        if (!o) {
            spdlog::error("{}", o.error().message);
            return 2;
        }
        if (!sim_scenario.empty()) {
            cfg->backend = firmware::Backend::sim;
            cfg->sim.scenario = o->sim.scenario;
        }
        if (!stream.empty())
            cfg->stream.destination = o->stream.destination;
    }
    // The sim's scenarios are the sim board's to know (firmware/board/): a bad one is a bad
    // configuration all the same.
    if (cfg->backend == firmware::Backend::sim) {
        if (auto sc = firmware::sim_board_config(*cfg); !sc) {
            spdlog::error("{}", sc.error().message);
            return 2;
        }
    }
    if (frames > 0)
        cfg->max_frames = frames;
    if (!state_dir.empty())
        cfg->state_dir = state_dir;
    if (!record_dir.empty()) {
        cfg->record_dir = record_dir;
        cfg->record_at_start = true;
    }

    // The control channel's key: without one the port is not opened at all.
    std::optional<net::control::Key> key;
    if (!cfg->control.key_file.empty()) {
        auto k = net::control::load_key(cfg->control.key_file);
        if (!k) {
            spdlog::error("{}: control.key_file: {}", cfg->source.string(), k.error().message);
            return 2;
        }
        key = *k;
    }

    // SIGTERM/SIGINT are taken synchronously by the main loop: blocked before any thread starts so
    // that every thread inherits the mask.
    sigset_t sigs;
    sigemptyset(&sigs);
    sigaddset(&sigs, SIGTERM);
    sigaddset(&sigs, SIGINT);
    pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

    sd_notify(0, "STATUS=starting (building the pipeline)");
    // A tracker snapshot's age is taken now, not after the board's start-up (the sim prerenders).
    const auto started_at = std::filesystem::file_time_type::clock::now();
    auto board = firmware::make_board(*cfg);
    auto pipeline = board ? firmware::Pipeline::create(*cfg, std::move(*board), started_at)
                          : Result<std::unique_ptr<firmware::Pipeline>>(board.error());
    if (!pipeline) {
        spdlog::error("{}", pipeline.error().message);
        sd_notifyf(0, "STATUS=failed: %s", pipeline.error().message.c_str());
        return 1;
    }
    const int64_t t_start = mono_ns();
    if (auto st = (*pipeline)->start(); !st) {
        spdlog::error("start: {}", st.error().message);
        return 1;
    }
    firmware::Controller controller(**pipeline, *cfg);
    std::unique_ptr<net::control::ControlServer> server;
    std::atomic<bool> control_stop{false};
    std::thread control_thread;
    if (key) {
        net::control::ControlServerOptions o;
        const auto colon = cfg->control.listen.rfind(':');
        o.listen_address = cfg->control.listen.substr(0, colon);
        o.port = uint16_t(std::stoi(cfg->control.listen.substr(colon + 1)));
        o.key = *key;
        auto srv = net::control::ControlServer::open(
            o, [&controller](const net::control::Request& r) { return controller.handle(r); });
        if (!srv) {
            spdlog::error("control.listen {}: {}", cfg->control.listen, srv.error().message);
            (void)(*pipeline)->stop();
            return 1;
        }
        server = std::move(*srv);
        spdlog::info("control channel listening on {}:{}", o.listen_address, server->port());
        control_thread = std::thread([&] {
            while (!control_stop)
                if (auto st = server->poll(100'000'000); !st)
                    spdlog::warn("control: {}", st.error().message);
        });
    } else {
        spdlog::info("control: no control.key_file, the control port is not opened");
    }
    firmware::Panel panel;
    if (cfg->panel.enabled) {
        auto p = firmware::open_panel(
            *cfg, [&controller](hal::panel::Press x) { controller.on_press(x); });
        if (!p) {
            spdlog::error("panel: {}", p.error().message);
            control_stop = true;
            if (control_thread.joinable())
                control_thread.join();
            (void)(*pipeline)->stop();
            return 1;
        }
        panel = std::move(*p);
        controller.set_led(panel.led.get());
    }
    sd_notify(0, "READY=1\nSTATUS=capturing");
    spdlog::info("capturing at {} Hz, streaming to {}", cfg->trigger.rate_hz,
                 cfg->stream.destination);

    uint64_t watchdog_us = 0;
    const bool watchdog = sd_watchdog_enabled(0, &watchdog_us) > 0;
    int64_t next_ping = 0, next_health = mono_ns() + int64_t(cfg->health_period_ms) * 1'000'000;
    uint64_t last_paired = 0;
    int64_t last_progress = mono_ns();
    bool logged_tracking = false;
    int signal_seen = 0;
    while (!(*pipeline)->finished()) {
        timespec wait{0, 50'000'000};
        const int s = sigtimedwait(&sigs, nullptr, &wait);
        if (s == SIGTERM || s == SIGINT) {
            signal_seen = s;
            sd_notify(0, "STOPPING=1\nSTATUS=stopping");
            spdlog::info("{}: stopping", s == SIGTERM ? "SIGTERM" : "SIGINT");
            break;
        }
        const int64_t now = mono_ns();
        controller.tick(now);
        const auto h = (*pipeline)->health();
        if (!logged_tracking && (*pipeline)->tracking()) {
            logged_tracking = true;
            spdlog::info("first mesh frame published {:.3f} s after start ({})",
                         double(now - t_start) / 1e9,
                         h.rest.tracking_from_state ? "tracking resumed from the state dir"
                         : h.rest.from_state        ? "rest model from the state dir"
                                                    : "new rest pose");
        }
        if (h.capture.paired != last_paired) {
            last_paired = h.capture.paired;
            last_progress = now;
        }
        // The watchdog is fed only while frames keep coming (or during the first seconds): a
        // pipeline that hangs gets the daemon restarted by systemd.
        const bool alive = now - last_progress < 3'000'000'000LL || h.capture.paired == 0;
        if (watchdog && alive && now >= next_ping) {
            sd_notify(0, "WATCHDOG=1");
            next_ping = now + int64_t(watchdog_us) * 500;  // half the period
        }
        if (now >= next_health) {
            next_health = now + int64_t(cfg->health_period_ms) * 1'000'000;
            const std::string line = firmware::health_line(h);
            spdlog::info("{}", line);
            sd_notifyf(0, "STATUS=%s", line.c_str());
        }
    }
    if (panel.button)
        panel.button->stop();
    // The pipeline first: a rest capture the control thread waits on ends ("stopped").
    control_stop = true;
    auto st = (*pipeline)->stop();
    if (control_thread.joinable())
        control_thread.join();
    if (panel.led)
        panel.led->stop();
    const auto h = (*pipeline)->health();
    spdlog::info("{}", firmware::health_line(h));
    const net::control::ControlCounters cc =
        server ? server->counters() : net::control::ControlCounters{};
    if (!summary.empty() &&
        !write_summary(summary, h, double(mono_ns() - t_start) / 1e9, cc, controller.counters()))
        spdlog::error("{}: cannot write the summary", summary);
    if (!st) {
        spdlog::error("stop: {}", st.error().message);
        return 1;
    }
    (void)signal_seen;
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "skincapd: %s\n", e.what());
        return 1;
    }
}
