// SPDX-License-Identifier: Apache-2.0
// `skincap ctl`: operates a box over its authenticated control channel
// (docs/control-protocol.md): status, rest pose, takes (start, stop, list, fetch), stream
// destination; `keygen` makes the pre-shared key. Exit codes: 0 done, 1 the box refused (its
// reason printed) or a local failure, 2 bad usage or key, 3 no authentic answer from the box
// (no connection, timeout, closed, forged).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <regex>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "progress.hpp"
#include "skincap/net/control/control_client.hpp"

namespace skincap::tools {
namespace {

namespace fs = std::filesystem;
namespace ctl = net::control;
using nlohmann::json;

constexpr int kExitRefused = 1, kExitUsage = 2, kExitNoBox = 3;

// Ends the command with an exit code and a message (printed by run()).
struct Failure {
    int code;
    std::string message;
};

struct CtlArgs {
    std::string box, key_file, out;
    double timeout_s = 5.0;
    bool json = false;
    double countdown_s = 0;
    std::string name, destination;
    bool no_record = false, no_stream = false;
    std::string fetch_out = ".";
};

fs::path default_key_file() {
    if (const char* env = std::getenv("SKINCAP_KEY_FILE"); env != nullptr && *env != '\0')
        return env;
    const char* home = std::getenv("HOME");
    return fs::path(home != nullptr ? home : ".") / ".config" / "skincap" / "control.key";
}

int64_t ns(double s) {
    return int64_t(std::llround(s * 1e9));
}

bool valid_take_name(const std::string& n) {
    static const std::regex re("[A-Za-z0-9._-]{1,64}");
    return std::regex_match(n, re) && n != "." && n != "..";
}

std::string human_bytes(double b) {
    const char* units[] = {"B", "KB", "MB", "GB", "TB"};
    int u = 0;
    while (b >= 1000 && u < 4) {
        b /= 1000;
        ++u;
    }
    char s[32];
    std::snprintf(s, sizeof s, u == 0 ? "%.0f %s" : "%.1f %s", b, units[u]);
    return s;
}

std::string text_of(const json& v) {
    if (v.is_string())
        return v.get<std::string>();
    if (v.is_number_float()) {
        char s[32];
        std::snprintf(s, sizeof s, "%.4g", v.get<double>());
        return s;
    }
    return v.dump();
}

// A connection and the calls on it; errors become Failures with the right exit code.
class Session {
  public:
    explicit Session(const CtlArgs& a) : a_(a) {
        if (a.box.empty())
            throw Failure{kExitUsage, "--box ADDR[:PORT] is required (the box's address)"};
        const fs::path kf = a.key_file.empty() ? default_key_file() : fs::path(a.key_file);
        auto key = ctl::load_key(kf);
        if (!key) {
            std::string msg = key.error().message;
            if (key.error().code == Errc::not_found)
                msg += "\n  make one with `skincap ctl keygen --out " + kf.string() +
                       "`, install the same file on the box, or pass --key-file (or set "
                       "SKINCAP_KEY_FILE)";
            throw Failure{kExitUsage, msg};
        }
        auto c = ctl::ControlClient::connect(a.box, *key, ns(a.timeout_s));
        if (!c)
            throw Failure{c.error().code == Errc::invalid_argument ? kExitUsage : kExitNoBox,
                          c.error().message};
        client_ = std::move(*c);
    }

    // The reply, ok or not (the caller decides); no reply is a Failure (exit 3).
    ctl::Reply call_any(const std::string& cmd, json args = json::object(), double extra_s = 0) {
        auto r = client_->call({cmd, std::move(args)}, ns(a_.timeout_s + extra_s));
        if (!r)
            throw Failure{r.error().code == Errc::invalid_argument ? kExitUsage : kExitNoBox,
                          r.error().message};
        return std::move(*r);
    }
    // The reply; a refusal is a Failure (exit 1) with the box's reason.
    ctl::Reply call(const std::string& cmd, json args = json::object(), double extra_s = 0) {
        ctl::Reply r = call_any(cmd, std::move(args), extra_s);
        if (!r.ok) {
            if (a_.json)
                std::printf("%s\n", r.body.dump(2).c_str());
            throw Failure{kExitRefused, "the box refused '" + cmd + "': " + r.error};
        }
        return r;
    }
    const std::string& box() const { return client_->box(); }

  private:
    const CtlArgs& a_;
    std::unique_ptr<ctl::ControlClient> client_;
};

void print_rest(const json& rest) {
    if (!rest.is_object()) {
        std::printf("rest pose: none (ask for one: skincap ctl rest)\n");
        return;
    }
    std::printf("rest pose: %s vertices, mu %s mm, sigma %s mm\n",
                text_of(rest.value("vertices", json(0))).c_str(),
                text_of(rest.value("mu_mm", json(0.0))).c_str(),
                text_of(rest.value("sigma_mm", json(0.0))).c_str());
}

// The state every reply carries, on a few lines.
void print_state(const std::string& box, const json& s) {
    if (!s.is_object()) {
        std::printf("box %s: no state in the reply\n", box.c_str());
        return;
    }
    std::printf("box %s: %s\n", box.c_str(), s.value("mode", std::string("?")).c_str());
    const std::string take = s.value("take", std::string());
    std::printf("take:      %s\n", take.empty() ? "(none)" : take.c_str());
    std::printf("stream:    %s (%s)\n", s.value("stream", std::string("?")).c_str(),
                s.value("streaming", false) ? "streaming" : "not streaming");
    print_rest(s.contains("rest") ? s["rest"] : json());
    if (!s.contains("health") || !s["health"].is_object())
        return;
    const json& h = s["health"];
    // The main counters first, in this order; the rest with --json.
    const std::vector<std::vector<std::string>> lines = {
        {"paired", "unpaired", "camera_drops", "camera_restarts", "trigger_missed"},
        {"tracked", "track_errors", "core_drops", "published", "publish_failures"},
        {"recorded", "record_dropped", "record_errors", "latency_p50_ms", "latency_p99_ms"},
    };
    bool any = false;
    for (const auto& line : lines) {
        std::string text;
        for (const auto& k : line)
            if (h.contains(k))
                text += (text.empty() ? "" : ", ") + k + " " + text_of(h[k]);
        if (!text.empty()) {
            std::printf("%s%s\n", any ? "           " : "health:    ", text.c_str());
            any = true;
        }
    }
    if (!any && !h.empty()) {  // a box with other counters: all of them
        std::string text;
        for (const auto& [k, v] : h.items())
            text += (text.empty() ? "" : ", ") + k + " " + text_of(v);
        std::printf("health:    %s\n", text.c_str());
    }
}

const json& state_of(const ctl::Reply& r) {
    static const json none;
    return r.body.contains("state") ? r.body["state"] : none;
}

int cmd_status(const CtlArgs& a) {
    Session s(a);
    const ctl::Reply r = s.call("status");
    if (a.json)
        std::printf("%s\n", r.body.dump(2).c_str());
    else
        print_state(s.box(), state_of(r));
    return 0;
}

int cmd_rest(const CtlArgs& a) {
    Session s(a);
    if (a.countdown_s > 0 && !a.json)
        std::fprintf(stderr, "rest pose in %.0f s: the actor holds the rest pose...\n",
                     a.countdown_s);
    // The box replies once the pose is captured (after the countdown and its attempt).
    const ctl::Reply r = s.call("rest", {{"countdown_s", a.countdown_s}}, a.countdown_s + 5.0);
    if (a.json) {
        std::printf("%s\n", r.body.dump(2).c_str());
        return 0;
    }
    const json res = r.body.value("result", json::object());
    std::printf("rest pose captured: %s vertices (%s rows x %s cols), mu %s mm, sigma %s mm\n",
                text_of(res.value("vertices", json(0))).c_str(),
                text_of(res.value("rows", json(0))).c_str(),
                text_of(res.value("cols", json(0))).c_str(),
                text_of(res.value("mu_mm", json(0.0))).c_str(),
                text_of(res.value("sigma_mm", json(0.0))).c_str());
    std::printf("mode: %s\n", state_of(r).value("mode", std::string("?")).c_str());
    return 0;
}

int cmd_simple(const CtlArgs& a, const std::string& cmd, json args) {
    Session s(a);
    const ctl::Reply r = s.call(cmd, std::move(args));
    if (a.json)
        std::printf("%s\n", r.body.dump(2).c_str());
    else
        print_state(s.box(), state_of(r));
    return 0;
}

int cmd_takes(const CtlArgs& a) {
    Session s(a);
    const ctl::Reply r = s.call("takes");
    if (a.json) {
        std::printf("%s\n", r.body.dump(2).c_str());
        return 0;
    }
    const json list = r.body.value("takes", json::array());
    if (list.empty()) {
        std::printf("no takes on box %s\n", s.box().c_str());
        return 0;
    }
    std::printf("%-32s %8s %10s  %s\n", "take", "frames", "size", "complete");
    for (const auto& t : list)
        std::printf("%-32s %8s %10s  %s\n", t.value("name", std::string("?")).c_str(),
                    text_of(t.value("frames", json(0))).c_str(),
                    human_bytes(t.value("bytes", 0.0)).c_str(),
                    t.value("complete", false) ? "yes" : "no (recording or interrupted)");
    return 0;
}

// A path the box listed, safe to create below the take's folder: relative, no "." or "..".
bool safe_relative(const std::string& p) {
    if (p.empty() || p.front() == '/' || p.find('\\') != std::string::npos ||
        p.find('\0') != std::string::npos)
        return false;
    for (const auto& part : fs::path(p))
        if (part.empty() || part == "." || part == "..")
            return false;
    return true;
}

struct RemoveUnlessKept {
    fs::path dir;
    bool keep = false;
    ~RemoveUnlessKept() {
        if (!keep) {
            std::error_code ec;
            fs::remove_all(dir, ec);
        }
    }
};

int cmd_fetch(const CtlArgs& a) {
    if (!valid_take_name(a.name))
        throw Failure{kExitUsage, "take name '" + a.name + "' is not 1..64 of [A-Za-z0-9._-]"};
    const fs::path out_dir = a.fetch_out;
    const fs::path final_dir = out_dir / a.name;
    const fs::path partial = out_dir / (a.name + ".partial");
    std::error_code ec;
    if (fs::exists(final_dir, ec))
        throw Failure{kExitRefused, final_dir.string() + " exists: not overwritten"};
    if (fs::exists(partial, ec))
        throw Failure{kExitRefused,
                      partial.string() + " exists (an interrupted fetch?): remove it first"};
    if (!fs::is_directory(out_dir, ec))
        throw Failure{kExitUsage, "--out " + out_dir.string() + ": not a folder"};

    Session s(a);
    const ctl::Reply listing = s.call("files", {{"name", a.name}});
    const json files = listing.body.value("files", json::array());
    if (!files.is_array())
        throw Failure{kExitNoBox, "box " + s.box() + ": files: no list in the reply"};
    struct Item {
        std::string path;
        uint64_t size;
    };
    std::vector<Item> items;
    uint64_t total = 0;
    for (const auto& f : files) {
        if (!f.is_object() || !f.contains("path") || !f["path"].is_string() ||
            !f.contains("size") || !f["size"].is_number_unsigned())
            throw Failure{kExitNoBox, "box " + s.box() + ": files: an entry without path and size"};
        Item it{f["path"].get<std::string>(), f["size"].get<uint64_t>()};
        if (!safe_relative(it.path))
            throw Failure{kExitRefused, "box " + s.box() + " listed an unsafe path '" + it.path +
                                            "': not fetched"};
        total += it.size;
        items.push_back(std::move(it));
    }

    if (!fs::create_directory(partial, ec) || ec)
        throw Failure{kExitRefused, "cannot create " + partial.string() + ": " + ec.message()};
    RemoveUnlessKept cleanup{partial};
    Progress progress("fetch " + a.name + " [KiB]", (total + 1023) / 1024);
    uint64_t done = 0;
    for (const Item& it : items) {
        const fs::path dest = partial / it.path;
        fs::create_directories(dest.parent_path(), ec);
        std::ofstream out(dest, std::ios::binary | std::ios::trunc);
        if (!out)
            throw Failure{kExitRefused, "cannot write " + dest.string()};
        uint64_t offset = 0;
        for (bool eof = false; !eof;) {
            const ctl::Reply r = s.call("fetch", {{"name", a.name},
                                                  {"file", it.path},
                                                  {"offset", offset},
                                                  {"length", ctl::kMaxReplyDataBytes}});
            const json& b = r.body;
            const auto field = [&](const char* k) -> uint64_t {
                if (!b.contains(k) || !b[k].is_number_unsigned())
                    throw Failure{kExitNoBox, "box " + s.box() + ": fetch " + it.path + ": no '" +
                                                  k + "' in the reply"};
                return b[k].get<uint64_t>();
            };
            const uint64_t size = field("size"), at = field("offset");
            eof = b.value("eof", false);
            if (size != it.size)
                throw Failure{kExitRefused, it.path +
                                                " changed on the box: " + std::to_string(size) +
                                                " bytes, listed " + std::to_string(it.size)};
            if (at != offset || offset + r.data.size() > size ||
                eof != (offset + r.data.size() == size) || (r.data.empty() && !eof))
                throw Failure{kExitNoBox, "box " + s.box() + ": fetch " + it.path +
                                              ": inconsistent chunk at offset " +
                                              std::to_string(offset)};
            out.write(reinterpret_cast<const char*>(r.data.data()), std::streamsize(r.data.size()));
            if (!out)
                throw Failure{kExitRefused, "cannot write " + dest.string()};
            offset += r.data.size();
            done += r.data.size();
            progress.update((done + 1023) / 1024, it.path);
        }
        out.close();
        if (!out || fs::file_size(dest, ec) != it.size || ec)
            throw Failure{kExitRefused, dest.string() + ": size on disk is not the box's " +
                                            std::to_string(it.size) + " bytes"};
    }
    progress.finish();
    fs::rename(partial, final_dir, ec);
    if (ec)
        throw Failure{kExitRefused, "cannot rename " + partial.string() + " to " +
                                        final_dir.string() + ": " + ec.message()};
    cleanup.keep = true;
    std::printf("fetched take %s from box %s: %zu files, %s, into %s\n", a.name.c_str(),
                s.box().c_str(), items.size(), human_bytes(double(total)).c_str(),
                final_dir.c_str());
    return 0;
}

int cmd_keygen(const CtlArgs& a) {
    const fs::path f = a.out;
    std::error_code ec;
    const fs::path parent = f.parent_path();
    if (!parent.empty() && !fs::exists(parent, ec)) {
        fs::create_directories(parent, ec);
        if (ec)
            throw Failure{kExitUsage, "cannot create " + parent.string() + ": " + ec.message()};
        fs::permissions(parent, fs::perms::owner_all, ec);
    }
    if (auto st = ctl::write_new_key(f); !st)
        throw Failure{kExitUsage, st.error().message};
    std::printf("wrote a new control key to %s (mode 0600)\n", f.c_str());
    std::printf(
        "install the same file on the box (skincapd.yml: control.key_file), and keep it "
        "private\n");
    return 0;
}

}  // namespace

Command register_ctl(CLI::App& app) {
    auto a = std::make_shared<CtlArgs>();
    auto which = std::make_shared<std::string>();
    CLI::App* sub = app.add_subcommand(
        "ctl", "Operate a box over its authenticated control channel (TCP " +
                   std::to_string(ctl::kDefaultPort) + ", docs/control-protocol.md)");
    sub->require_subcommand(1);
    sub->add_option("--box", a->box, "The box: ADDR or ADDR:PORT (default port 9871)");
    sub->add_option("--key-file", a->key_file,
                    "Pre-shared key (default: $SKINCAP_KEY_FILE, else "
                    "~/.config/skincap/control.key)");
    sub->add_option("--timeout", a->timeout_s, "Seconds to wait for the box, per request")
        ->check(CLI::Range(0.1, 600.0));
    sub->add_flag("--json", a->json, "Print the reply's body as JSON");

    auto take_name = CLI::Validator(
        [](std::string& s) {
            return valid_take_name(s) ? std::string()
                                      : "take name '" + s + "' is not 1..64 of [A-Za-z0-9._-]";
        },
        "NAME");
    auto add = [&](const char* name, const char* what) {
        CLI::App* c = sub->add_subcommand(name, what);
        c->callback([which, name] { *which = name; });
        return c;
    };
    add("status", "Mode, take, stream, rest pose and health counters");
    add("rest", "Capture the rest pose (the actor stands still)")
        ->add_option("--countdown", a->countdown_s, "Seconds before the capture (0..30)")
        ->check(CLI::Range(0.0, 30.0));
    CLI::App* start = add("start", "Start a take: record it and/or stream it");
    start->add_option("NAME", a->name, "The take's name")->required()->check(take_name);
    start->add_flag("--no-record", a->no_record, "Do not record raw frames on the box");
    start->add_flag("--no-stream", a->no_stream, "Do not stream meshes during the take");
    add("stop", "Stop the running take");
    add("stream", "Stream meshes to ADDR:PORT (UDP) from the next frame")
        ->add_option("DESTINATION", a->destination, "ADDR:PORT")
        ->required();
    add("takes", "List the takes recorded on the box");
    CLI::App* fetch = add("fetch", "Copy a take from the box into DIR/NAME");
    fetch->add_option("NAME", a->name, "The take's name")->required()->check(take_name);
    fetch->add_option("--out", a->fetch_out, "Folder to fetch into (default: .)");
    add("keygen", "Make a new random pre-shared key file (mode 0600)")
        ->add_option("--out", a->out, "The key file to write (never overwritten)")
        ->required();

    Runner run = [a, which]() -> int {
        try {
            const std::string& w = *which;
            if (w == "keygen")
                return cmd_keygen(*a);
            if (w == "status")
                return cmd_status(*a);
            if (w == "rest")
                return cmd_rest(*a);
            if (w == "start")
                return cmd_simple(
                    *a, "start",
                    {{"name", a->name}, {"record", !a->no_record}, {"stream", !a->no_stream}});
            if (w == "stop")
                return cmd_simple(*a, "stop", json::object());
            if (w == "stream") {
                if (a->destination.find(':') == std::string::npos)
                    throw Failure{kExitUsage, "stream: '" + a->destination + "' is not ADDR:PORT"};
                return cmd_simple(*a, "stream", {{"destination", a->destination}});
            }
            if (w == "takes")
                return cmd_takes(*a);
            if (w == "fetch")
                return cmd_fetch(*a);
            throw Failure{kExitUsage, "no command"};
        } catch (const Failure& f) {
            std::fprintf(stderr, "skincap ctl: %s\n", f.message.c_str());
            return f.code;
        }
    };
    return {sub, run, kExitUsage};
}

}  // namespace skincap::tools
