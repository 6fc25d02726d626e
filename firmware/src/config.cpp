// SPDX-License-Identifier: Apache-2.0
#include "skincap/firmware/config.hpp"

#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "skincap/core/base/mesh.hpp"

namespace skincap::firmware {
namespace {

// yaml-cpp reports with exceptions; they stop here and become an error naming the key.
struct Bad {
    std::string key, what;
};

std::string join(const std::string& prefix, const std::string& key) {
    return prefix.empty() ? key : prefix + "." + key;
}

template <typename T>
T scalar(const YAML::Node& n, const std::string& key, const char* kind) {
    if (!n.IsScalar())
        throw Bad{key, std::string("must be ") + kind};
    try {
        return n.as<T>();
    } catch (const YAML::Exception&) {
        throw Bad{key, std::string("must be ") + kind + ", got '" + n.Scalar() + "'"};
    }
}

uint32_t u32(const YAML::Node& n, const std::string& key, uint32_t lo, uint32_t hi) {
    // yaml-cpp's as<uint32_t> wraps "-1"; read as a wide signed number and check the range.
    const auto v = scalar<long long>(n, key, "an integer");
    if (v < lo || v > hi)
        throw Bad{key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " +
                           std::to_string(v)};
    return uint32_t(v);
}

double real(const YAML::Node& n, const std::string& key, double lo, double hi) {
    const auto v = scalar<double>(n, key, "a number");
    if (!std::isfinite(v) || v < lo || v > hi) {
        std::ostringstream s;
        s << "must be in [" << lo << ", " << hi << "], got " << n.Scalar();
        throw Bad{key, s.str()};
    }
    return v;
}

bool flag(const YAML::Node& n, const std::string& key) {
    return scalar<bool>(n, key, "true or false");
}

std::string text(const YAML::Node& n, const std::string& key) {
    return scalar<std::string>(n, key, "a string");
}

// A mapping whose keys must all be known: each handler reads its key's value.
using Handlers = std::map<std::string, std::function<void(const YAML::Node&, const std::string&)>>;

void section(const YAML::Node& n, const std::string& prefix, const Handlers& h) {
    if (!n.IsMap())
        throw Bad{prefix.empty() ? "(top level)" : prefix, "must be a mapping of keys"};
    std::set<std::string> seen;
    for (const auto& kv : n) {
        const std::string key = kv.first.Scalar();
        const std::string full = join(prefix, key);
        auto it = h.find(key);
        if (it == h.end()) {
            std::string known;
            for (const auto& [k, _] : h)
                known += (known.empty() ? "" : ", ") + k;
            throw Bad{full, "unknown key (known here: " + known + ")"};
        }
        if (!seen.insert(key).second)
            throw Bad{full, "given twice"};
        it->second(kv.second, full);
    }
}

void check_endpoint(const std::string& v, const std::string& key) {
    const auto colon = v.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == v.size())
        throw Bad{key, "must be ADDR:PORT, got '" + v + "'"};
    const std::string port = v.substr(colon + 1);
    if (port.find_first_not_of("0123456789") != std::string::npos || port.size() > 5 ||
        std::stoi(port) < 1 || std::stoi(port) > 65535)
        throw Bad{key, "port must be 1..65535, got '" + port + "'"};
}

DaemonConfig parse(const YAML::Node& root) {
    DaemonConfig c;
    if (!root || root.IsNull())
        return c;  // an empty file: all defaults
    section(
        root, "",
        {{"backend",
          [&](const YAML::Node& n, const std::string& k) {
              const auto v = text(n, k);
              if (v == "sim")
                  c.backend = Backend::sim;
              else if (v == "hardware")
                  c.backend = Backend::hardware;
              else
                  throw Bad{k, "must be sim or hardware, got '" + v + "'"};
          }},
         {"sim",
          [&](const YAML::Node& n, const std::string& k) {
              section(
                  n, k,
                  {{"scenario",
                    [&](const YAML::Node& v, const std::string& kk) {
                        // Checked against the sim's scenarios where the board is made
                        // (firmware/board/): the daemon itself knows no sim world.
                        c.sim.scenario = text(v, kk);
                    }},
                   {"seed", [&](const YAML::Node& v,
                                const std::string& kk) { c.sim.seed = u32(v, kk, 0, UINT32_MAX); }},
                   {"square_mm",
                    [&](const YAML::Node& v, const std::string& kk) {
                        c.sim.square_mm = real(v, kk, 1, 100);
                    }},
                   {"prerender_frames",
                    [&](const YAML::Node& v, const std::string& kk) {
                        c.sim.prerender_frames = u32(v, kk, 2, 3600);
                    }},
                   {"readout_us",
                    [&](const YAML::Node& v, const std::string& kk) {
                        c.sim.readout_us = u32(v, kk, 0, 1'000'000);
                    }},
                   {"faults", [&](const YAML::Node& v, const std::string& kk) {
                        auto& f = c.sim.faults;
                        section(
                            v, kk,
                            {{"drop_probability",
                              [&](auto& x, auto& k3) { f.drop_probability = real(x, k3, 0, 1); }},
                             {"stall_left_at",
                              [&](auto& x, auto& k3) {
                                  f.stall_left_at = u32(x, k3, 0, UINT32_MAX);
                              }},
                             {"stall_frames",
                              [&](auto& x, auto& k3) {
                                  f.stall_frames = u32(x, k3, 0, 1'000'000);
                              }},
                             {"jitter_us",
                              [&](auto& x, auto& k3) { f.jitter_us = real(x, k3, 0, 100'000); }}});
                    }}});
          }},
         {"cameras",
          [&](const YAML::Node& n, const std::string& k) {
              auto& s = c.cameras;
              section(
                  n, k,
                  {{"left", [&](auto& v, auto& kk) { s.left = text(v, kk); }},
                   {"right", [&](auto& v, auto& kk) { s.right = text(v, kk); }},
                   {"width_px", [&](auto& v, auto& kk) { s.width_px = u32(v, kk, 16, 8192); }},
                   {"height_px", [&](auto& v, auto& kk) { s.height_px = u32(v, kk, 16, 8192); }},
                   {"exposure_us",
                    [&](auto& v, auto& kk) { s.exposure_us = u32(v, kk, 15, 1'000'000); }},
                   {"gain", [&](auto& v, auto& kk) { s.gain = real(v, kk, 1.0, 64.0); }},
                   {"buffers", [&](auto& v, auto& kk) { s.buffers = u32(v, kk, 2, 32); }},
                   {"timeout_ms",
                    [&](auto& v, auto& kk) { s.timeout_ms = u32(v, kk, 10, 60'000); }},
                   {"calibration", [&](auto& v, auto& kk) { s.calibration = text(v, kk); }}});
          }},
         {"trigger",
          [&](const YAML::Node& n, const std::string& k) {
              auto& s = c.trigger;
              section(n, k,
                      {{"role",
                        [&](auto& v, auto& kk) {
                            const std::string role = text(v, kk);
                            if (role != "master" && role != "slave")
                                throw Bad{kk, "must be master or slave, got '" + role + "'"};
                            s.role = role == "master" ? TriggerRole::master : TriggerRole::slave;
                        }},
                       {"chip", [&](auto& v, auto& kk) { s.chip = text(v, kk); }},
                       {"line", [&](auto& v, auto& kk) { s.line = u32(v, kk, 0, 1023); }},
                       {"rate_hz", [&](auto& v, auto& kk) { s.rate_hz = real(v, kk, 1, 240); }}});
          }},
         {"stream",
          [&](const YAML::Node& n, const std::string& k) {
              auto& s = c.stream;
              section(n, k,
                      {{"destination",
                        [&](auto& v, auto& kk) {
                            s.destination = text(v, kk);
                            check_endpoint(s.destination, kk);
                        }},
                       {"interface_address",
                        [&](auto& v, auto& kk) { s.interface_address = text(v, kk); }},
                       {"box_name",
                        [&](auto& v, auto& kk) {
                            s.box_name = text(v, kk);
                            if (s.box_name.empty() || s.box_name.size() > 63)
                                throw Bad{kk, "must be 1 to 63 characters"};
                        }},
                       {"keyframe_interval",
                        [&](auto& v, auto& kk) { s.keyframe_interval = u32(v, kk, 1, 100000); }}});
          }},
         {"queues",
          [&](const YAML::Node& n, const std::string& k) {
              section(
                  n, k,
                  {{"pairs", [&](auto& v, auto& kk) { c.queues.pairs = u32(v, kk, 1, 64); }},
                   {"record", [&](auto& v, auto& kk) { c.queues.record = u32(v, kk, 1, 1024); }}});
          }},
         {"rest",
          [&](const YAML::Node& n, const std::string& k) {
              section(n, k,
                      {{"at_start",
                        [&](auto& v, auto& kk) {
                            const auto t = text(v, kk);
                            if (t != "learn" && t != "wait")
                                throw Bad{kk, "must be learn or wait, got '" + t + "'"};
                            c.rest.learn_at_start = t == "learn";
                        }},
                       {"attempt_ms",
                        [&](auto& v, auto& kk) { c.rest.attempt_ms = u32(v, kk, 100, 60'000); }}});
          }},
         {"tracking_state",
          [&](const YAML::Node& n, const std::string& k) {
              auto& s = c.tracking_state;
              section(n, k,
                      {{"save_period_ms",
                        [&](auto& v, auto& kk) { s.save_period_ms = u32(v, kk, 0, 3'600'000); }},
                       {"resume_max_age_s",
                        [&](auto& v, auto& kk) { s.resume_max_age_s = u32(v, kk, 0, 86'400); }}});
          }},
         {"control",
          [&](const YAML::Node& n, const std::string& k) {
              section(n, k,
                      {{"key_file", [&](auto& v, auto& kk) { c.control.key_file = text(v, kk); }},
                       {"listen", [&](auto& v, auto& kk) {
                            c.control.listen = text(v, kk);
                            // Port 0: an ephemeral port, logged at start (tests).
                            const bool ephemeral =
                                c.control.listen.size() > 2 && c.control.listen.ends_with(":0");
                            if (!ephemeral)
                                check_endpoint(c.control.listen, kk);
                        }}});
          }},
         {"panel",
          [&](const YAML::Node& n, const std::string& k) {
              auto& s = c.panel;
              section(
                  n, k,
                  {{"enabled", [&](auto& v, auto& kk) { s.enabled = flag(v, kk); }},
                   {"chip", [&](auto& v, auto& kk) { s.chip = text(v, kk); }},
                   {"button_line", [&](auto& v, auto& kk) { s.button_line = u32(v, kk, 0, 1023); }},
                   {"led_line", [&](auto& v, auto& kk) { s.led_line = u32(v, kk, 0, 1023); }},
                   {"button_active_low",
                    [&](auto& v, auto& kk) { s.button_active_low = flag(v, kk); }},
                   {"led_active_low", [&](auto& v, auto& kk) { s.led_active_low = flag(v, kk); }},
                   {"long_press_ms",
                    [&](auto& v, auto& kk) { s.long_press_ms = u32(v, kk, 300, 10'000); }},
                   {"rest_countdown_s",
                    [&](auto& v, auto& kk) { s.rest_countdown_s = u32(v, kk, 0, 30); }}});
          }},
         {"fabric_square_mm",
          [&](const YAML::Node& n, const std::string& k) {
              c.fabric_square_mm = real(n, k, 1, 100);
          }},
         {"fabric_around_squares",
          [&](const YAML::Node& n, const std::string& k) {
              const uint32_t a = u32(n, k, 0, 32767);
              if (a != 0 && a < uint32_t(core::kMinGridPeriod))
                  throw Bad{k,
                            "must be 0 (an open fabric) or at least 3, got " + std::to_string(a)};
              c.fabric_around_squares = int(a);
          }},
         {"state_dir",
          [&](const YAML::Node& n, const std::string& k) {
              c.state_dir = text(n, k);
              if (c.state_dir.empty())
                  throw Bad{k, "must not be empty"};
          }},
         {"record_dir",
          [&](const YAML::Node& n, const std::string& k) { c.record_dir = text(n, k); }},
         {"record_at_start",
          [&](const YAML::Node& n, const std::string& k) { c.record_at_start = flag(n, k); }},
         {"record_format",
          [&](const YAML::Node& n, const std::string& k) {
              const std::string format = text(n, k);
              if (format != "png" && format != "pgm")
                  throw Bad{k, "must be png or pgm, got '" + format + "'"};
              c.record_format = format == "pgm" ? RecordFormat::pgm : RecordFormat::png;
          }},
         {"health_period_ms",
          [&](const YAML::Node& n, const std::string& k) {
              c.health_period_ms = u32(n, k, 100, 3'600'000);
          }},
         {"max_frames", [&](const YAML::Node& n, const std::string& k) {
              c.max_frames = u32(n, k, 0, UINT32_MAX);
          }}});
    if (c.record_at_start && c.record_dir.empty())
        throw Bad{"record_at_start", "needs record_dir"};
    if (c.panel.enabled && c.panel.button_line == c.panel.led_line)
        throw Bad{"panel.led_line", "must differ from panel.button_line"};
    if (c.panel.enabled && c.panel.chip == c.trigger.chip &&
        (c.panel.button_line == c.trigger.line || c.panel.led_line == c.trigger.line))
        throw Bad{"panel", "a panel line is the trigger line (trigger.line)"};
    if (c.sim.faults.jitter_us * 2e-6 >= 1.0 / c.trigger.rate_hz)
        throw Bad{"sim.faults.jitter_us", "must be below half the trigger period"};
    if (c.queues.pairs >= c.cameras.buffers)
        throw Bad{"queues.pairs", "must be below cameras.buffers (" +
                                      std::to_string(c.cameras.buffers) +
                                      "): queued pairs hold the cameras' buffers"};
    if (c.cameras.exposure_us * 1e-6 >= 1.0 / c.trigger.rate_hz)
        throw Bad{"cameras.exposure_us", "must be shorter than a trigger period (" +
                                             std::to_string(1e6 / c.trigger.rate_hz) + " us)"};
    return c;
}

}  // namespace

Result<DaemonConfig> parse_config(std::string_view yaml, const std::string& origin) {
    try {
        DaemonConfig c = parse(YAML::Load(std::string(yaml)));
        c.source = origin;
        return c;
    } catch (const Bad& b) {
        return make_error(Errc::invalid_argument, origin + ": " + b.key + ": " + b.what);
    } catch (const YAML::Exception& e) {
        return make_error(Errc::invalid_argument, origin + ": not valid YAML: " + e.what());
    }
}

Result<DaemonConfig> load_config(const std::filesystem::path& file) {
    std::ifstream in(file);
    if (!in)
        return make_error(Errc::not_found, file.string() + ": cannot read the configuration");
    std::ostringstream ss;
    ss << in.rdbuf();
    return parse_config(ss.str(), file.string());
}

}  // namespace skincap::firmware
