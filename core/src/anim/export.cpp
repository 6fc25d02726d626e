// SPDX-License-Identifier: Apache-2.0
// OBJ, PC2 and BVH writers (hand-written: no Debian C++ library for these formats).
#include "skincap/core/anim/export.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>

#include "skincap/core/io/file.hpp"
#include "skincap/core/io/yaml.hpp"

namespace skincap::core {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr char kPc2Magic[12] = {'P', 'O', 'I', 'N', 'T', 'C', 'A', 'C', 'H', 'E', '2', '\0'};

// Shortest text that reads back to the same float: OBJ and PC2 then carry identical values.
void put_float(std::string& out, float v) {
    char b[32];
    const auto r = std::to_chars(b, b + sizeof b, v);
    out.append(b, r.ptr);
}

void put_fixed(std::string& out, double v) {
    char b[48];
    std::snprintf(b, sizeof b, "%.6f", v == 0 ? 0.0 : v);  // no "-0.000000"
    out += b;
}

void put_u32(std::string& out, uint32_t v) {
    for (int i = 0; i < 4; ++i)
        out.push_back(char((v >> (8 * i)) & 0xff));
}
void put_f32(std::string& out, float f) {
    uint32_t v = 0;
    std::memcpy(&v, &f, 4);
    put_u32(out, v);
}
uint32_t get_u32(const std::string& b, size_t at) {
    uint32_t v = 0;
    for (int i = 0; i < 4; ++i)
        v |= uint32_t(uint8_t(b[at + size_t(i)])) << (8 * i);
    return v;
}
float get_f32(const std::string& b, size_t at) {
    const uint32_t v = get_u32(b, at);
    float f = 0;
    std::memcpy(&f, &v, 4);
    return f;
}

}  // namespace

cv::Matx33d camera_to_export() {
    return {1, 0, 0, 0, -1, 0, 0, 0, -1};
}

Status write_obj(const std::filesystem::path& file, const ObjFile& obj) {
    const bool uv = !obj.uv.empty();
    if (uv && obj.uv.size() != obj.pos.size())
        return make_error(Errc::invalid_argument, file.string() + ": one UV per vertex expected");
    std::string s;
    s.reserve(obj.pos.size() * 48 + obj.quads.size() * 40 + 512);
    for (const std::string& c : obj.comments)
        s += "# " + c + "\n";
    s += "o " + obj.object + "\n";
    for (const cv::Point3f& p : obj.pos) {
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
            return make_error(Errc::invalid_argument,
                              file.string() + ": a non-finite vertex position");
        s += "v ";
        put_float(s, p.x);
        s += ' ';
        put_float(s, p.y);
        s += ' ';
        put_float(s, p.z);
        s += '\n';
    }
    for (const cv::Point2f& t : obj.uv) {
        s += "vt ";
        put_float(s, t.x);
        s += ' ';
        put_float(s, t.y);
        s += '\n';
    }
    s += obj.smooth ? "s 1\n" : "s off\n";
    for (const auto& q : obj.quads) {
        s += 'f';
        for (uint32_t i : q) {
            if (i >= obj.pos.size())
                return make_error(Errc::invalid_argument, file.string() + ": a face names vertex " +
                                                              std::to_string(i) + " of " +
                                                              std::to_string(obj.pos.size()));
            const std::string n = std::to_string(i + 1);  // OBJ counts from 1
            s += ' ' + n;
            if (uv)
                s += '/' + n;
        }
        s += '\n';
    }
    return write_file_atomically(file, s);
}

Status write_pc2(const std::filesystem::path& file, const PointCache& cache) {
    std::string s;
    s.reserve(32 + cache.samples.size() * cache.points * 12);
    s.append(kPc2Magic, sizeof kPc2Magic);
    put_u32(s, 1);
    put_u32(s, cache.points);
    put_f32(s, cache.start_frame);
    put_f32(s, cache.sample_rate);
    put_u32(s, uint32_t(cache.samples.size()));
    for (size_t f = 0; f < cache.samples.size(); ++f) {
        const auto& sample = cache.samples[f];
        if (sample.size() != cache.points)
            return make_error(Errc::invalid_argument,
                              file.string() + ": sample " + std::to_string(f) + " has " +
                                  std::to_string(sample.size()) + " points, expected " +
                                  std::to_string(cache.points));
        for (const cv::Point3f& p : sample) {
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
                return make_error(
                    Errc::invalid_argument,
                    file.string() + ": sample " + std::to_string(f) + " has a non-finite position");
            put_f32(s, p.x);
            put_f32(s, p.y);
            put_f32(s, p.z);
        }
    }
    return write_file_atomically(file, s);
}

Result<PointCache> parse_pc2(const std::string& b, const std::string& name) {
    if (b.size() < 32 || std::memcmp(b.data(), kPc2Magic, sizeof kPc2Magic) != 0)
        return make_error(Errc::parse_error, name + ": not a PC2 file (no POINTCACHE2 header)");
    if (get_u32(b, 12) != 1)
        return make_error(Errc::parse_error, name + ": PC2 version " +
                                                 std::to_string(get_u32(b, 12)) + ", expected 1");
    PointCache c;
    c.points = get_u32(b, 16);
    c.start_frame = get_f32(b, 20);
    c.sample_rate = get_f32(b, 24);
    const uint64_t n = get_u32(b, 28);
    if (uint64_t(b.size()) != 32 + n * uint64_t(c.points) * 12)
        return make_error(Errc::parse_error, name + ": " + std::to_string(b.size()) +
                                                 " bytes, the header says " +
                                                 std::to_string(32 + n * uint64_t(c.points) * 12));
    size_t at = 32;
    c.samples.resize(size_t(n));
    for (auto& sample : c.samples) {
        sample.resize(c.points);
        for (cv::Point3f& p : sample) {
            p = {get_f32(b, at), get_f32(b, at + 4), get_f32(b, at + 8)};
            at += 12;
        }
    }
    return c;
}

Result<PointCache> read_pc2(const std::filesystem::path& file) {
    auto bytes = read_file(file, size_t{4} << 30);
    if (!bytes)
        return bytes.error();
    return parse_pc2(*bytes, file.string());
}

cv::Vec3d euler_zxy_deg(const cv::Matx33d& m) {
    // M = Rz(a) Rx(b) Ry(c): M(2,1) = sin b, M(2,0) = -cos b sin c, M(2,2) = cos b cos c,
    // M(0,1) = -sin a cos b, M(1,1) = cos a cos b.
    const double sb = std::max(-1.0, std::min(1.0, m(2, 1)));
    const double b = std::asin(sb);
    double a = 0, c = 0;
    if (std::abs(sb) < 1 - 1e-12) {
        a = std::atan2(-m(0, 1), m(1, 1));
        c = std::atan2(-m(2, 0), m(2, 2));
    } else {
        a = std::atan2(m(1, 0), m(0, 0));  // gimbal lock: all of the turn about z
    }
    return {a * 180 / kPi, b * 180 / kPi, c * 180 / kPi};
}

cv::Matx33d rotation_zxy_deg(const cv::Vec3d& zxy) {
    const double a = zxy[0] * kPi / 180, b = zxy[1] * kPi / 180, c = zxy[2] * kPi / 180;
    const cv::Matx33d rz(std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1);
    const cv::Matx33d rx(1, 0, 0, 0, std::cos(b), -std::sin(b), 0, std::sin(b), std::cos(b));
    const cv::Matx33d ry(std::cos(c), 0, std::sin(c), 0, 1, 0, -std::sin(c), 0, std::cos(c));
    return rz * rx * ry;
}

Status write_bvh(const std::filesystem::path& file, const std::vector<BvhJoint>& joints,
                 const std::vector<std::vector<BvhPose>>& frames, double frame_time_s) {
    const std::string name = file.string();
    if (joints.empty() || joints[0].parent != -1)
        return make_error(Errc::invalid_argument, name + ": the first joint must be the root");
    for (size_t j = 1; j < joints.size(); ++j)
        if (joints[j].parent < 0 || size_t(joints[j].parent) >= j)
            return make_error(Errc::invalid_argument,
                              name + ": joint '" + joints[j].name + "' must follow its parent");
    if (!(frame_time_s > 0) || !std::isfinite(frame_time_s))
        return make_error(Errc::invalid_argument, name + ": frame time must be positive");
    std::vector<std::vector<size_t>> children(joints.size());
    for (size_t j = 1; j < joints.size(); ++j)
        children[size_t(joints[j].parent)].push_back(j);
    std::vector<size_t> order;  // channel order: depth first, as the hierarchy is written
    std::string s = "HIERARCHY\n";
    std::function<void(size_t, int)> put = [&](size_t j, int depth) {
        const std::string ind(size_t(depth) * 2, ' ');
        const BvhJoint& bj = joints[j];
        const cv::Point3d off =
            bj.parent < 0 ? bj.rest_pos_mm : bj.rest_pos_mm - joints[size_t(bj.parent)].rest_pos_mm;
        s += ind + (depth == 0 ? "ROOT " : "JOINT ") + bj.name + "\n" + ind + "{\n";
        s += ind + "  OFFSET ";
        put_fixed(s, off.x);
        s += ' ';
        put_fixed(s, off.y);
        s += ' ';
        put_fixed(s, off.z);
        s += "\n" + ind +
             "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n";
        order.push_back(j);
        for (size_t c : children[j])
            put(c, depth + 1);
        if (children[j].empty()) {
            s += ind + "  End Site\n" + ind + "  {\n" + ind + "    OFFSET ";
            put_fixed(s, bj.end_site_mm.x);
            s += ' ';
            put_fixed(s, bj.end_site_mm.y);
            s += ' ';
            put_fixed(s, bj.end_site_mm.z);
            s += "\n" + ind + "  }\n";
        }
        s += ind + "}\n";
    };
    put(0, 0);
    char b[64];
    std::snprintf(b, sizeof b, "%.9g", frame_time_s);
    s += "MOTION\nFrames: " + std::to_string(frames.size()) + "\nFrame Time: " + b + "\n";
    std::vector<cv::Matx33d> world(joints.size());
    for (size_t f = 0; f < frames.size(); ++f) {
        if (frames[f].size() != joints.size())
            return make_error(Errc::invalid_argument,
                              name + ": frame " + std::to_string(f) + " has " +
                                  std::to_string(frames[f].size()) + " joints");
        // World rotation of each joint: its frame now against its frame at rest.
        for (size_t j = 0; j < joints.size(); ++j)
            world[j] = frames[f][j].frame * joints[j].rest_frame.t();
        bool first = true;
        for (size_t j : order) {
            const int p = joints[j].parent;
            const cv::Point3d& pos = frames[f][j].pos_mm;
            cv::Vec3d t(pos.x, pos.y, pos.z);
            cv::Matx33d local = world[j];
            if (p >= 0) {
                const cv::Point3d& pp = frames[f][size_t(p)].pos_mm;
                const cv::Matx33d pt = world[size_t(p)].t();
                t = pt * cv::Vec3d(pos.x - pp.x, pos.y - pp.y, pos.z - pp.z);
                local = pt * world[j];
            }
            const cv::Vec3d e = euler_zxy_deg(local);
            for (double v : {t[0], t[1], t[2], e[0], e[1], e[2]}) {
                if (!std::isfinite(v))
                    return make_error(Errc::invalid_argument,
                                      name + ": frame " + std::to_string(f) + ", joint '" +
                                          joints[j].name + "': a non-finite value");
                if (!first)
                    s += ' ';
                first = false;
                put_fixed(s, v);
            }
        }
        s += '\n';
    }
    return write_file_atomically(file, s);
}

}  // namespace skincap::core
