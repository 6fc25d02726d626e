// SPDX-License-Identifier: Apache-2.0
// `skincap export`: a reconstructed sequence (the PLY folder of `skincap reconstruct`) out as the
// files animation software loads: the cage as OBJ + PC2 point cache, its Catmull-Clark preview, the
// rig's joints as BVH (docs/rig-format.md).
#include <cstdio>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "commands.hpp"
#include "progress.hpp"
#include "skincap/core/anim/rig.hpp"
#include "skincap/core/anim/sequence.hpp"
#include "skincap/core/io/rest_model_file.hpp"
#include "skincap/core/track/rest_model.hpp"

namespace skincap::tools {
namespace {

namespace fs = std::filesystem;

struct Args {
    std::string in, rig, out, name, target;
    std::vector<std::string> formats{"obj", "subd", "bvh"};
    double fps = 0;
    int levels = 2;
    bool force = false;
};

// File names and the OBJ object name: a portable character set.
std::string sanitized(const std::string& s) {
    std::string o;
    for (char c : s) {
        const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
                        (c >= '0' && c <= '9') || c == '_' || c == '-' || c == '.';
        o += ok ? c : '_';
    }
    while (!o.empty() && o.front() == '.')
        o.erase(o.begin());
    return o.empty() ? "take" : o;
}

// What `skincap reconstruct` recorded beside the frames (sequence.yml): the take's name and the
// trigger's frame rate. Optional: other sources of PLY folders have none.
struct SequenceInfo {
    std::string take;
    double frame_rate_hz = 0;
};
SequenceInfo sequence_info(const fs::path& in) {
    SequenceInfo info;
    const fs::path seq = in / "sequence.yml";
    if (!fs::exists(seq))
        return info;
    try {
        cv::FileStorage f(seq.string(), cv::FileStorage::READ | cv::FileStorage::FORMAT_YAML);
        if (f.isOpened() && f["take"].isString())
            info.take = f["take"].string();
        if (f.isOpened() && f["frame_rate_hz"].isReal())
            info.frame_rate_hz = double(f["frame_rate_hz"]);
    } catch (const cv::Exception&) {
        // A damaged sequence.yml costs the name and rate only: both have fallbacks.
    }
    if (!(info.frame_rate_hz > 0 && info.frame_rate_hz < 1e6))
        info.frame_rate_hz = 0;
    return info;
}

// The take's name: --name, else sequence.yml's, else the folder's name.
std::string take_name(const Args& a, const SequenceInfo& info) {
    if (!a.name.empty())
        return sanitized(a.name);
    if (!info.take.empty())
        return sanitized(info.take);
    fs::path p = fs::absolute(a.in).lexically_normal();
    if (p.filename().empty())
        p = p.parent_path();
    return sanitized(p.filename().string());
}

int run(const Args& a) {
    auto rig = core::read_rig(a.rig);
    if (!rig)
        throw std::runtime_error(rig.error().message);
    core::ExportOptions opts;
    opts.cage = opts.subdivision = opts.bvh = false;
    for (const std::string& f : a.formats) {
        if (f == "obj")
            opts.cage = true;
        else if (f == "subd")
            opts.subdivision = true;
        else if (f == "bvh")
            opts.bvh = true;
    }
    opts.subdivision_levels = a.levels;
    if (!a.target.empty()) {
        auto t = core::read_target_skeleton(a.target);
        if (!t)
            throw std::runtime_error(t.error().message);
        opts.target = std::move(*t);
        opts.target_file = a.target;
    }
    if (fs::exists(a.out) && !a.force)
        throw std::runtime_error("--out " + a.out + " exists (use --force)");

    core::MeshSequence seq;
    {
        Progress progress("read", 0);
        auto s = core::read_ply_sequence(a.in, [&](size_t done, size_t total) {
            if (done == 1)
                progress = Progress("read", total);
            progress.update(done);
        });
        progress.finish();
        if (!s)
            throw std::runtime_error(s.error().message);
        seq = std::move(*s);
    }
    const SequenceInfo info = sequence_info(a.in);
    opts.name = take_name(a, info);
    // --fps, else the trigger's rate, else the capture times'.
    opts.fps = a.fps > 0                ? a.fps
               : info.frame_rate_hz > 0 ? info.frame_rate_hz
                                        : core::frame_rate_hz(seq);
    if (!(opts.fps > 0))
        throw std::runtime_error(a.in +
                                 ": the PLY frames carry no capture times to give the frame rate; "
                                 "pass --fps");

    // Joints named by pixel use the rest pose's projections in frame 0's left image.
    std::vector<cv::Point2f> rest_px;
    bool by_pixel = false;
    for (const auto& j : rig->joints)
        by_pixel = by_pixel || j.by_pixel;
    if (by_pixel) {
        const fs::path rm = fs::path(a.in) / "rest_model.yml";
        auto rest = core::load_rest_model(rm);
        if (!rest)
            throw std::runtime_error(a.rig + ": joints given by pixel need " + rm.string() + ": " +
                                     rest.error().message);
        std::map<std::pair<int, int>, cv::Point2f> at;
        for (size_t v = 0; v < rest->topology->vertex_count(); ++v)
            at[{rest->topology->grid_uv[v].x, rest->topology->grid_uv[v].y}] = rest->rest_px[0][v];
        const float far = 1e30f;  // a corner the rest model lacks is never the nearest
        for (const cv::Point2i& uv : seq.rest_topology->grid_uv) {
            auto it = at.find({uv.x, uv.y});
            rest_px.push_back(it == at.end() ? cv::Point2f(far, far) : it->second);
        }
    }

    fs::path partial = a.out;
    partial += ".partial";
    fs::remove_all(partial);
    fs::create_directories(partial);
    Progress progress("export", 0);
    auto r = core::export_sequence(seq, *rig, a.rig, rest_px, opts, partial,
                                   [&](size_t done, size_t total) {
                                       if (done == 1)
                                           progress = Progress("export", total);
                                       progress.update(done);
                                   });
    progress.finish();
    if (!r) {
        fs::remove_all(partial);
        throw std::runtime_error(r.error().message);
    }
    if (fs::exists(a.out))
        fs::remove_all(a.out);  // --force
    fs::rename(partial, a.out);

    std::printf(
        "exported %zu frames of '%s' at %.6g Hz: %zu cage vertices, %zu quads, %zu joints\n",
        seq.pos_mm.size(), opts.name.c_str(), opts.fps, r->cage_vertices, r->cage_quads,
        rig->joints.size());
    if (opts.target)
        std::printf("registered to %s: scale %.6f\n", a.target.c_str(), r->scale);
    for (const fs::path& f : r->files)
        std::printf("  %s\n", (fs::absolute(a.out) / f.filename()).string().c_str());
    return 0;
}

}  // namespace

Command register_export(CLI::App& app) {
    auto args = std::make_shared<Args>();
    CLI::App* sub = app.add_subcommand(
        "export", "Export a reconstructed sequence as OBJ + PC2, a subdivided preview and BVH");
    sub->add_option("--in", args->in, "Folder of frame_NNNNNN.ply (skincap reconstruct --out)")
        ->required();
    sub->add_option("--rig", args->rig, "Rig file: joints and hierarchy (docs/rig-format.md)")
        ->required();
    sub->add_option("--out", args->out, "Output folder")->required();
    sub->add_option("--format", args->formats,
                    "What to write: obj (cage + PC2 + states), subd (Catmull-Clark preview), bvh")
        ->delimiter(',')
        ->check(CLI::IsMember({"obj", "subd", "bvh"}));
    sub->add_option("--name", args->name, "Take name for the files (default: from the input)");
    sub->add_option(
           "--fps", args->fps,
           "Frame rate [Hz] (default: the trigger's, from sequence.yml, else the capture times)")
        ->check(number_above_zero(false, " [Hz]"));
    sub->add_option("--target", args->target,
                    "Target skeleton: register and scale to its joints (docs/rig-format.md)");
    sub->add_option("--subdiv-levels", args->levels, "Catmull-Clark levels of the preview")
        ->check(CLI::Range(1, 4));
    sub->add_flag("--force", args->force, "Replace an existing output folder");
    return {sub, [args] { return run(*args); }};
}

}  // namespace skincap::tools
