// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/anim/sequence.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <system_error>
#include <utility>

#include "skincap/core/anim/export.hpp"
#include "skincap/core/anim/subdivision.hpp"
#include "skincap/core/io/file.hpp"
#include "skincap/core/io/ply.hpp"
#include "skincap/core/io/yaml.hpp"

namespace skincap::core {

namespace fs = std::filesystem;

namespace {

std::string frame_file(uint64_t i) {
    char b[64];
    std::snprintf(b, sizeof b, "frame_%06llu.ply", (unsigned long long)i);
    return b;
}

// Index of a `frame_NNNNNN.ply` name, or -1.
int64_t frame_number(const std::string& n) {
    if (n.size() < 16 || n.rfind("frame_", 0) != 0 || n.substr(n.size() - 4) != ".ply")
        return -1;
    const std::string digits = n.substr(6, n.size() - 10);
    if (digits.size() > 12 || digits.empty())
        return -1;
    int64_t v = 0;
    for (char c : digits) {
        if (c < '0' || c > '9')
            return -1;
        v = v * 10 + (c - '0');
    }
    return n == frame_file(uint64_t(v)) ? v : -1;
}

std::string uv_text(cv::Point2i uv) {
    return "(" + std::to_string(uv.x) + "," + std::to_string(uv.y) + ")";
}

std::string number(double v) {
    char b[64];
    std::snprintf(b, sizeof b, "%.17g", v);
    return b;
}

// The OBJ's object: a quad mesh's positions, UVs and faces in single precision.
void set_mesh(ObjFile& obj, std::string object, const QuadMesh& m) {
    obj.object = std::move(object);
    for (const cv::Point3d& p : m.pos)
        obj.pos.push_back(cv::Point3f(float(p.x), float(p.y), float(p.z)));
    for (const cv::Point2d& t : m.uv)
        obj.uv.push_back(cv::Point2f(float(t.x), float(t.y)));
    obj.quads = m.quads;
}

cv::Point3f to_f(const cv::Vec3d& v) {
    return {float(v[0]), float(v[1]), float(v[2])};
}

}  // namespace

Result<MeshSequence> read_ply_sequence(const fs::path& dir, const ProgressFn& progress) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        return make_error(Errc::not_found, dir.string() + ": not a folder");
    std::vector<int64_t> present;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const int64_t k = frame_number(it->path().filename().string());
        if (k >= 0)
            present.push_back(k);
    }
    if (ec)
        return make_error(Errc::io_error, dir.string() + ": " + ec.message());
    if (present.empty())
        return make_error(Errc::not_found, dir.string() + ": no frame_NNNNNN.ply files");
    std::sort(present.begin(), present.end());
    for (size_t i = 0; i < present.size(); ++i)
        if (present[i] != int64_t(i))
            return make_error(Errc::not_found,
                              (dir / frame_file(i)).string() +
                                  ": missing (frames are numbered 0, 1, 2, ... without gaps; the "
                                  "next present is " +
                                  frame_file(uint64_t(present[i])) + ")");
    MeshSequence seq;
    const size_t n = present.size();
    std::vector<MeshFrame> frames;
    for (size_t i = 0; i < n; ++i) {
        const fs::path file = dir / frame_file(i);
        auto f = read_ply(file);
        if (!f)
            return f.error();
        if (f->frame_index != i)
            return make_error(Errc::parse_error, file.string() + ": says frame_index " +
                                                     std::to_string(f->frame_index) +
                                                     ", expected " + std::to_string(i));
        if (i > 0) {
            const MeshTopology& prev = *frames.back().topology;
            const MeshTopology& cur = *f->topology;
            if (cur.vertex_count() < prev.vertex_count())
                return make_error(Errc::parse_error, file.string() + ": " +
                                                         std::to_string(cur.vertex_count()) +
                                                         " vertices, the frame before has " +
                                                         std::to_string(prev.vertex_count()) +
                                                         " (a sequence never loses vertices)");
            if (cur.period != prev.period)
                return make_error(Errc::parse_error,
                                  file.string() + ": grid period " + uv_text(cur.period) +
                                      ", the frame before has " + uv_text(prev.period) +
                                      " (a different topology: not one sequence)");
            for (size_t v = 0; v < prev.vertex_count(); ++v)
                if (cur.grid_uv[v] != prev.grid_uv[v])
                    return make_error(Errc::parse_error,
                                      file.string() + ": vertex " + std::to_string(v) + " is " +
                                          uv_text(cur.grid_uv[v]) + ", the frame before has " +
                                          uv_text(prev.grid_uv[v]) +
                                          " (a different topology: not one sequence)");
        }
        seq.files.push_back(file);
        seq.capture_ns.push_back(f->capture_ns);
        frames.push_back(std::move(*f));
        if (progress)
            progress(i + 1, n);
    }
    seq.rest_topology = frames.front().topology;
    seq.topology = frames.back().topology;
    const size_t nv = seq.topology->vertex_count();
    // Vertices not yet in the lattice take their first known position.
    std::vector<cv::Point3f> first(nv);
    std::vector<uint8_t> known(nv, 0);
    for (const MeshFrame& f : frames)
        for (size_t v = 0; v < f.pos_mm.size(); ++v)
            if (!known[v]) {
                known[v] = 1;
                first[v] = f.pos_mm[v];
            }
    seq.pos_mm.resize(n);
    seq.state.resize(n);
    for (size_t i = 0; i < n; ++i) {
        seq.pos_mm[i] = frames[i].pos_mm;
        seq.pos_mm[i].resize(nv);
        seq.state[i].assign(nv, kStateAbsent);
        for (size_t v = 0; v < nv; ++v) {
            if (v < frames[i].pos_mm.size())
                seq.state[i][v] = uint8_t(frames[i].state[v]);
            else
                seq.pos_mm[i][v] = first[v];
        }
    }
    return seq;
}

double frame_rate_hz(const MeshSequence& seq) {
    std::vector<int64_t> d;
    for (size_t i = 1; i < seq.capture_ns.size(); ++i) {
        if (seq.capture_ns[i] <= seq.capture_ns[i - 1])
            return 0;  // unknown or not increasing: not a time base
        d.push_back(seq.capture_ns[i] - seq.capture_ns[i - 1]);
    }
    if (d.empty())
        return 0;
    std::nth_element(d.begin(), d.begin() + std::ptrdiff_t(d.size() / 2), d.end());
    return 1e9 / double(d[d.size() / 2]);
}

namespace {

// Paper 7.2: the registration joints match the capture to the target (a rotation and translation,
// least squares), the distance between the two scale joints gives the scale.
Status fit_target(const std::vector<std::string>& rig_names, const std::vector<cv::Vec3d>& rest,
                  const TargetSkeleton& t, const std::string& file, ExportResult& r) {
    auto find = [&](const std::string& n) -> int {
        for (size_t i = 0; i < rig_names.size(); ++i)
            if (rig_names[i] == n)
                return int(i);
        return -1;
    };
    auto target = [&](const std::string& n) {
        for (size_t i = 0; i < t.names.size(); ++i)
            if (t.names[i] == n)
                return cv::Vec3d(t.pos_mm[i].x, t.pos_mm[i].y, t.pos_mm[i].z);
        return cv::Vec3d();
    };
    for (const std::string& n : t.register_names)
        if (find(n) < 0)
            return make_error(Errc::invalid_argument,
                              file + ": key 'register': '" + n + "' is not a joint of the rig");
    for (const std::string* n : {&t.scale_from, &t.scale_to})
        if (find(*n) < 0)
            return make_error(Errc::invalid_argument,
                              file + ": key 'scale': '" + *n + "' is not a joint of the rig");
    const double ours = cv::norm(rest[size_t(find(t.scale_to))] - rest[size_t(find(t.scale_from))]);
    const double theirs = cv::norm(target(t.scale_to) - target(t.scale_from));
    if (!(ours > 1e-9) || !(theirs > 1e-9))
        return make_error(
            Errc::invalid_argument,
            file + ": key 'scale': the two joints coincide (in the capture or the target)");
    const double s = theirs / ours;
    cv::Vec3d cp(0, 0, 0), cq(0, 0, 0);
    const double k = double(t.register_names.size());
    for (const std::string& n : t.register_names) {
        cp += rest[size_t(find(n))] / k;
        cq += target(n) / k;
    }
    cv::Matx33d h = cv::Matx33d::zeros();
    for (const std::string& n : t.register_names)
        h += (s * (rest[size_t(find(n))] - cp)) * (target(n) - cq).t();
    cv::Mat w, u, vt;
    cv::SVD::compute(cv::Mat(h), w, u, vt);
    if (w.at<double>(1) <= 1e-9 * std::max(1.0, w.at<double>(0)))
        return make_error(Errc::invalid_argument,
                          file +
                              ": key 'register': the joints are collinear in the capture or "
                              "the target (a rotation needs three that are not)");
    const cv::Matx33d um(u), vm(vt);
    const double d = cv::determinant(vm.t() * um.t()) < 0 ? -1 : 1;
    r.rotation = vm.t() * cv::Matx33d(1, 0, 0, 0, 1, 0, 0, 0, d) * um.t();
    r.scale = s;
    r.translation_mm = cq - s * (r.rotation * cp);
    return {};
}

}  // namespace

Result<ExportResult> export_sequence(const MeshSequence& seq, const Rig& rig,
                                     const std::string& rig_file,
                                     const std::vector<cv::Point2f>& rest_left_px,
                                     const ExportOptions& opts, const fs::path& out_dir,
                                     const ProgressFn& progress) {
    ExportResult r;
    const size_t nf = seq.pos_mm.size();
    if (nf == 0 || !seq.topology || !seq.rest_topology)
        return make_error(Errc::invalid_argument, "export: the sequence has no frames");
    if (!(opts.fps > 0) || !std::isfinite(opts.fps))
        return make_error(Errc::invalid_argument, "export: the frame rate must be positive");
    auto joints = resolve_joints(rig, *seq.rest_topology, rest_left_px, rig_file);
    if (!joints)
        return joints.error();
    std::vector<std::string> joint_names;
    for (const JointCorners& j : *joints)
        joint_names.push_back(j.name);

    // Camera frame -> export frame (Y-up), then the target skeleton's similarity, if any.
    const cv::Matx33d c = camera_to_export();
    auto rest_poses =
        compute_joints(*joints, seq.pos_mm[0],
                       std::vector<VertexState>(seq.pos_mm[0].size(), VertexState::triangulated));
    if (opts.target) {
        std::vector<cv::Vec3d> rest;
        for (const JointPose& p : rest_poses)
            rest.push_back(c * cv::Vec3d(p.pos_mm.x, p.pos_mm.y, p.pos_mm.z));
        if (Status s = fit_target(joint_names, rest, *opts.target, opts.target_file, r); !s)
            return s.error();
    }
    const cv::Matx33d lin = r.scale * (r.rotation * c);  // applied to positions
    const cv::Matx33d rot = r.rotation * c;              // applied to orientation frames
    auto out_pos = [&](const cv::Point3f& p) {
        return lin * cv::Vec3d(p.x, p.y, p.z) + r.translation_mm;
    };

    // The cage: every vertex that belongs to a quad, in the PLY's order (importers drop vertices in
    // no face, and the point cache must match the mesh vertex for vertex).
    const MeshTopology& topo = *seq.topology;
    std::vector<int32_t> cage_of(topo.vertex_count(), -1);
    std::vector<uint32_t> cage;
    for (const auto& q : topo.quads)
        for (uint32_t v : q)
            cage_of[v] = 0;
    for (size_t v = 0; v < cage_of.size(); ++v)
        if (cage_of[v] == 0) {
            cage_of[v] = int32_t(cage.size());
            cage.push_back(uint32_t(v));
        }
    if (cage.empty() && (opts.cage || opts.subdivision))
        return make_error(Errc::invalid_argument,
                          seq.files.back().string() + ": no quads: nothing to export as a mesh");
    QuadMesh base;
    for (uint32_t v : cage) {
        const cv::Vec3d p = out_pos(seq.pos_mm[0][v]);
        base.pos.emplace_back(p[0], p[1], p[2]);
    }
    {
        int umin = 0, umax = 0, vmin = 0, vmax = 0;
        for (size_t k = 0; k < cage.size(); ++k) {
            const cv::Point2i g = topo.grid_uv[cage[k]];
            umin = k == 0 ? g.x : std::min(umin, g.x);
            umax = k == 0 ? g.x : std::max(umax, g.x);
            vmin = k == 0 ? g.y : std::min(vmin, g.y);
            vmax = k == 0 ? g.y : std::max(vmax, g.y);
        }
        // One scale for u and v: the checker's squares stay square in texture space.
        const double span = std::max({umax - umin, vmax - vmin, 1});
        for (uint32_t v : cage)
            base.uv.emplace_back((topo.grid_uv[v].x - umin) / span,
                                 (topo.grid_uv[v].y - vmin) / span);
    }
    // Winding: the lattice's (u,v) handedness depends on the view it was numbered in. Faces are
    // turned so that at rest their normals face the cameras, i.e. out of the body, as importers
    // and renderers expect of a closed skin's front faces.
    double facing = 0;
    for (const auto& q : topo.quads) {
        const cv::Vec3f a(seq.pos_mm[0][q[0]]), b(seq.pos_mm[0][q[1]]), d(seq.pos_mm[0][q[3]]);
        facing += double((b - a).cross(d - a).dot(-a));  // camera at the origin
    }
    for (const auto& q : topo.quads) {
        std::array<uint32_t, 4> c = {uint32_t(cage_of[q[0]]), uint32_t(cage_of[q[1]]),
                                     uint32_t(cage_of[q[2]]), uint32_t(cage_of[q[3]])};
        if (facing < 0)
            std::swap(c[1], c[3]);
        base.quads.push_back(c);
    }
    r.cage_vertices = cage.size();
    r.cage_quads = base.quads.size();

    char rate[64];
    std::snprintf(rate, sizeof rate, "%.6g", opts.fps);
    const std::vector<std::string> about = {
        "skincap export: take '" + opts.name + "', " + std::to_string(nf) + " frames at " + rate +
            " Hz",
        "units: millimetres; axes: Y up, right-handed (x, -y, -z) of skincap's left-camera frame",
        "import in Blender with the defaults (forward -Z, up Y) for Z-up; scene unit scale 0.001",
        "grid (u,v) -> vt: (u - u_min) / span, (v - v_min) / span; see docs/rig-format.md"};
    auto add = [&](const std::string& file) { r.files.push_back(out_dir / file); };
    size_t work = 0;
    const size_t total = (opts.cage ? nf : 0) + (opts.subdivision ? nf : 0) + (opts.bvh ? nf : 0);
    auto tick = [&] {
        ++work;
        if (progress)
            progress(work, total);
    };

    if (opts.cage) {
        ObjFile obj;
        obj.comments = about;
        obj.comments.insert(obj.comments.begin() + 1,
                            "control cage of a Catmull-Clark subdivision surface (OBJ has no "
                            "subdivision flag: add a Subdivision Surface modifier); animation in " +
                                opts.name + ".pc2, vertex states in " + opts.name + ".states.csv");
        set_mesh(obj, opts.name, base);
        if (Status s = write_obj(out_dir / (opts.name + ".obj"), obj); !s)
            return s.error();
        add(opts.name + ".obj");
        PointCache pc;
        pc.points = uint32_t(cage.size());
        std::string states = "frame,capture_ns,states\n";
        for (size_t f = 0; f < nf; ++f) {
            std::vector<cv::Point3f> sample;
            sample.reserve(cage.size());
            states += std::to_string(f) + "," + std::to_string(seq.capture_ns[f]) + ",";
            for (uint32_t v : cage) {
                sample.push_back(to_f(out_pos(seq.pos_mm[f][v])));
                states += char('0' + seq.state[f][v]);
            }
            states += '\n';
            pc.samples.push_back(std::move(sample));
            tick();
        }
        if (Status s = write_pc2(out_dir / (opts.name + ".pc2"), pc); !s)
            return s.error();
        add(opts.name + ".pc2");
        if (Status s = write_file_atomically(out_dir / (opts.name + ".states.csv"), states); !s)
            return s.error();
        add(opts.name + ".states.csv");
    }

    if (opts.subdivision) {
        QuadMesh sub = catmull_clark(base, opts.subdivision_levels);
        r.subdivided_vertices = sub.pos.size();
        ObjFile obj;
        obj.comments = about;
        obj.comments.insert(obj.comments.begin() + 1, "Catmull-Clark preview of the cage, " +
                                                          std::to_string(opts.subdivision_levels) +
                                                          " levels; animation in " + opts.name +
                                                          ".subd.pc2");
        set_mesh(obj, opts.name + "_subd", sub);
        if (Status s = write_obj(out_dir / (opts.name + ".subd.obj"), obj); !s)
            return s.error();
        add(opts.name + ".subd.obj");
        PointCache pc;
        pc.points = uint32_t(sub.pos.size());
        QuadMesh m = base;
        for (size_t f = 0; f < nf; ++f) {
            for (size_t k = 0; k < cage.size(); ++k) {
                const cv::Vec3d p = out_pos(seq.pos_mm[f][cage[k]]);
                m.pos[k] = {p[0], p[1], p[2]};
            }
            const QuadMesh s = catmull_clark(m, opts.subdivision_levels);
            std::vector<cv::Point3f> sample;
            for (const cv::Point3d& p : s.pos)
                sample.push_back(cv::Point3f(float(p.x), float(p.y), float(p.z)));
            pc.samples.push_back(std::move(sample));
            tick();
        }
        if (Status s = write_pc2(out_dir / (opts.name + ".subd.pc2"), pc); !s)
            return s.error();
        add(opts.name + ".subd.pc2");
    }

    if (opts.bvh) {
        std::vector<BvhJoint> bj(joints->size());
        std::vector<std::vector<size_t>> children(joints->size());
        for (size_t j = 0; j < joints->size(); ++j) {
            bj[j].name = (*joints)[j].name;
            bj[j].parent = (*joints)[j].parent;
            const cv::Vec3d p = out_pos(seq.pos_mm[0][(*joints)[j].vertex]);
            bj[j].rest_pos_mm = {p[0], p[1], p[2]};
            bj[j].rest_frame = rot * rest_poses[j].frame;
            if (bj[j].parent >= 0)
                children[size_t(bj[j].parent)].push_back(j);
        }
        for (size_t j = 0; j < bj.size(); ++j) {
            if (!children[j].empty())
                continue;
            // A leaf's End Site: a quarter of its bone onward, or a square along u for a lone root.
            if (bj[j].parent >= 0)
                bj[j].end_site_mm =
                    0.25 * (bj[j].rest_pos_mm - bj[size_t(bj[j].parent)].rest_pos_mm);
            else
                bj[j].end_site_mm = cv::Point3d(bj[j].rest_frame(0, 0), bj[j].rest_frame(1, 0),
                                                bj[j].rest_frame(2, 0)) *
                                    (20.0 * r.scale);
        }
        std::vector<std::vector<BvhPose>> frames(nf);
        std::string csv = "frame,joint,state,x_mm,y_mm,z_mm,ux,uy,uz,nx,ny,nz\n";
        for (size_t f = 0; f < nf; ++f) {
            std::vector<VertexState> st(seq.state[f].size());
            for (size_t v = 0; v < st.size(); ++v)
                st[v] = VertexState(std::min<uint8_t>(seq.state[f][v], 3));
            const auto poses = compute_joints(*joints, seq.pos_mm[f], st);
            for (size_t j = 0; j < poses.size(); ++j) {
                BvhPose bp;
                const cv::Vec3d p =
                    lin * cv::Vec3d(poses[j].pos_mm.x, poses[j].pos_mm.y, poses[j].pos_mm.z) +
                    r.translation_mm;
                bp.pos_mm = {p[0], p[1], p[2]};
                bp.frame = rot * poses[j].frame;
                frames[f].push_back(bp);
                csv += std::to_string(f) + "," + (*joints)[j].name + "," +
                       std::to_string(int(poses[j].state));
                for (double x : {p[0], p[1], p[2], bp.frame(0, 0), bp.frame(1, 0), bp.frame(2, 0),
                                 bp.frame(0, 2), bp.frame(1, 2), bp.frame(2, 2)})
                    csv += "," + number(x);
                csv += '\n';
            }
            tick();
        }
        if (Status s = write_bvh(out_dir / (opts.name + ".bvh"), bj, frames, 1.0 / opts.fps); !s)
            return s.error();
        add(opts.name + ".bvh");
        if (Status s = write_file_atomically(out_dir / (opts.name + ".joints.csv"), csv); !s)
            return s.error();
        add(opts.name + ".joints.csv");
    }

    // The metadata no single format carries whole.
    std::string y = "%YAML:1.0\n---\n";
    y += "take: \"" + opts.name + "\"\n";
    y += "frames: " + std::to_string(nf) + "\n";
    y += "frame_rate_hz: " + number(opts.fps) + "\n";
    y += "units: millimetres\n";
    y += "axes: \"Y up, right-handed: (x, -y, -z) of the left-camera frame\"\n";
    y += "pc2_start_frame: 1\n";
    y += "scale: " + number(r.scale) + "\n";
    y += "rotation: [";
    for (int i = 0; i < 9; ++i)
        y += (i ? ", " : "") + number(r.rotation.val[i]);
    y += "]\ntranslation_mm: [" + number(r.translation_mm[0]) + ", " + number(r.translation_mm[1]) +
         ", " + number(r.translation_mm[2]) + "]\n";
    y += "cage_vertices: " + std::to_string(r.cage_vertices) + "\n";
    y += "joints: [";
    for (size_t j = 0; j < joint_names.size(); ++j)
        y += (j ? ", " : "") + joint_names[j];
    y += "]\n";
    if (Status s = write_file_atomically(out_dir / (opts.name + ".export.yml"), y); !s)
        return s.error();
    add(opts.name + ".export.yml");
    return r;
}

}  // namespace skincap::core
