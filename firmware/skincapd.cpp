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

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>
#include <yaml-cpp/yaml.h>
#include <CLI/CLI.hpp>

#include "skincap/firmware/config.hpp"
#include "skincap/firmware/controller.hpp"
#include "skincap/firmware/panel_lines.hpp"
#include "skincap/firmware/pipeline.hpp"
#include "skincap/hal/panel/panel.hpp"
#include "skincap/hal/sim/gpio_lines.hpp"
#include "skincap/net/control_server.hpp"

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
    e << YAML::Key << "triggers" << YAML::Value << h.triggers;
    e << YAML::Key << "trigger_missed" << YAML::Value << h.trigger_missed;
    e << YAML::Key << "frames_left" << YAML::Value << h.frames_left;
    e << YAML::Key << "frames_right" << YAML::Value << h.frames_right;
    e << YAML::Key << "camera_drops" << YAML::Value << h.camera_drops;
    e << YAML::Key << "camera_restarts" << YAML::Value << h.camera_restarts;
    e << YAML::Key << "paired" << YAML::Value << h.paired;
    e << YAML::Key << "unpaired" << YAML::Value << h.unpaired;
    e << YAML::Key << "core_drops" << YAML::Value << h.pairs_dropped;
    e << YAML::Key << "untracked" << YAML::Value << h.untracked;
    e << YAML::Key << "tracked" << YAML::Value << h.tracked;
    e << YAML::Key << "track_errors" << YAML::Value << h.track_errors;
    e << YAML::Key << "published" << YAML::Value << h.published;
    e << YAML::Key << "publish_failures" << YAML::Value << h.publish_failures;
    e << YAML::Key << "unstreamed" << YAML::Value << h.unstreamed;
    e << YAML::Key << "recorded" << YAML::Value << h.recorded;
    e << YAML::Key << "record_dropped" << YAML::Value << h.record_dropped;
    e << YAML::Key << "record_errors" << YAML::Value << h.record_errors;
    e << YAML::Key << "latency_p50_ms" << YAML::Value << double(h.latency_p50_ns) / 1e6;
    e << YAML::Key << "latency_p99_ms" << YAML::Value << double(h.latency_p99_ns) / 1e6;
    e << YAML::Key << "latency_max_ms" << YAML::Value << double(h.latency_max_ns) / 1e6;
    e << YAML::Key << "latency_mean_ms" << YAML::Value << double(h.latency_mean_ns) / 1e6;
    e << YAML::Key << "trigger_to_capture_ms" << YAML::Value
      << double(h.trigger_to_capture_ns) / 1e6;
    e << YAML::Key << "track_ms_mean" << YAML::Value << h.track_ms_mean;
    e << YAML::Key << "rest_from_state" << YAML::Value << h.rest_from_state;
    e << YAML::Key << "tracking_from_state" << YAML::Value << h.tracking_from_state;
    e << YAML::Key << "state_saves" << YAML::Value << h.state_saves;
    e << YAML::Key << "rest_vertices" << YAML::Value << h.rest_vertices;
    e << YAML::Key << "rest_attempts" << YAML::Value << h.rest_attempts;
    e << YAML::Key << "rest_failures" << YAML::Value << h.rest_failures;
    e << YAML::Key << "vertices" << YAML::Value << h.vertices;
    e << YAML::Key << "scored_frames" << YAML::Value << h.scored_frames;
    e << YAML::Key << "state0_rmse_mm" << YAML::Value << h.state0_rmse_mm;
    e << YAML::Key << "coverage" << YAML::Value << h.coverage;
    e << YAML::Key << "identity_errors" << YAML::Value << h.identity_errors;
    e << YAML::EndMap;
    const auto tmp = file.string() + ".tmp";
    FILE* f = std::fopen(tmp.c_str(), "w");
    if (f == nullptr)
        return false;
    const bool ok = std::fprintf(f, "%s\n", e.c_str()) > 0 && std::fclose(f) == 0;
    return ok && std::rename(tmp.c_str(), file.c_str()) == 0;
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
    auto pipeline = firmware::Pipeline::create(*cfg);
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
    std::unique_ptr<hal::panel::Button> button;
    std::unique_ptr<hal::panel::StatusLed> led;
    if (cfg->panel.enabled) {
        hal::panel::ButtonConfig bc;
        bc.active_low = cfg->panel.button_active_low;
        bc.long_press_ns = int64_t(cfg->panel.long_press_ms) * 1'000'000;
        auto on_press = [&controller](hal::panel::Press p) { controller.on_press(p); };
        Result<std::unique_ptr<hal::panel::Button>> b = make_error(Errc::internal, "");
        Result<std::unique_ptr<hal::panel::StatusLed>> l = make_error(Errc::internal, "");
        if (cfg->backend == firmware::Backend::hardware) {
            // Real lines (hal/gpiod); not_supported on a build without libgpiod.
            b = firmware::open_button(cfg->panel.chip, std::to_string(cfg->panel.button_line), bc,
                                      on_press);
            l = firmware::open_status_led(cfg->panel.chip, std::to_string(cfg->panel.led_line),
                                          cfg->panel.led_active_low);
        } else {
            // Sim lines: nothing presses this button; the LED's pattern goes to the journal.
            b = hal::panel::Button::start(
                std::make_unique<hal::sim::ScriptedInputLine>("sim-button"), bc, on_press);
            l = hal::panel::StatusLed::start(
                std::make_unique<hal::sim::RecordingLine>(4096, "sim-led"),
                cfg->panel.led_active_low);
        }
        if (!b || !l) {
            spdlog::error("panel: {}", !b ? b.error().message : l.error().message);
            control_stop = true;
            if (control_thread.joinable())
                control_thread.join();
            (void)(*pipeline)->stop();
            return 1;
        }
        button = std::move(*b);
        led = std::move(*l);
        controller.set_led(led.get());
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
                         h.tracking_from_state ? "tracking resumed from the state dir"
                         : h.rest_from_state   ? "rest model from the state dir"
                                               : "new rest pose");
        }
        if (h.paired != last_paired) {
            last_paired = h.paired;
            last_progress = now;
        }
        // The watchdog is fed only while frames keep coming (or during the first seconds): a
        // pipeline that hangs gets the daemon restarted by systemd.
        const bool alive = now - last_progress < 3'000'000'000LL || h.paired == 0;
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
    if (button)
        button->stop();
    // The pipeline first: a rest capture the control thread waits on ends ("stopped").
    control_stop = true;
    auto st = (*pipeline)->stop();
    if (control_thread.joinable())
        control_thread.join();
    if (led)
        led->stop();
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
