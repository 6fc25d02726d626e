// SPDX-License-Identifier: Apache-2.0
#include "skincap/core/io/ply.hpp"

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include "skincap/core/io/file.hpp"

namespace skincap::core {
namespace {

// Little-endian on every target skincap builds for (x86-64, aarch64); checked at compile time.
static_assert(sizeof(float) == 4 && sizeof(int32_t) == 4);
constexpr int32_t kMaxGridCoord = 1 << 20;

template <class T>
void put(std::string& out, T value) {
    char b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    out.append(b, sizeof(T));
}

Error parse_err(const std::string& name, const std::string& what) {
    return make_error(Errc::parse_error, name + ": " + what);
}

}  // namespace

Status write_ply(const std::filesystem::path& file, const MeshFrame& f) {
    if (!f.topology)
        return make_error(Errc::invalid_argument, file.string() + ": frame has no topology");
    const MeshTopology& t = *f.topology;
    if (f.pos_mm.size() != t.vertex_count() || f.state.size() != t.vertex_count()) {
        return make_error(Errc::invalid_argument,
                          file.string() + ": positions/states do not match topology");
    }
    for (size_t i = 0; i < t.vertex_count(); ++i) {
        const cv::Point3f& p = f.pos_mm[i];
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
            return make_error(Errc::invalid_argument,
                              file.string() + ": vertex " + std::to_string(i) + " is not finite");
    }
    std::string out;
    out.reserve(256 + t.vertex_count() * 21 + t.quads.size() * 17);
    std::ostringstream h;
    h << "ply\nformat binary_little_endian 1.0\n"
      << "comment skincap mesh frame, millimetres, left-camera frame (x right, y down, z forward)\n"
      << "comment frame_index " << f.frame_index << "\n"
      << "comment capture_ns " << f.capture_ns << "\n";
    // A fabric closed on itself (a sleeve's seam): the reader rebuilds neighbours across it. Only
    // then: open topologies are written as before the period existed.
    if (t.period != cv::Point2i(0, 0))
        h << "comment skincap_period " << t.period.x << " " << t.period.y << "\n";
    h << "element vertex " << t.vertex_count() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property int u\nproperty int v\nproperty uchar state\n"
      << "element face " << t.quads.size() << "\n"
      << "property list uchar int vertex_indices\nend_header\n";
    out += h.str();
    for (size_t i = 0; i < t.vertex_count(); ++i) {
        put(out, f.pos_mm[i].x);
        put(out, f.pos_mm[i].y);
        put(out, f.pos_mm[i].z);
        put(out, int32_t(t.grid_uv[i].x));
        put(out, int32_t(t.grid_uv[i].y));
        put(out, uint8_t(f.state[i]));
    }
    for (const auto& q : t.quads) {
        put(out, uint8_t(4));
        for (uint32_t idx : q)
            put(out, int32_t(idx));
    }
    return write_file_atomically(file, out);
}

Result<MeshFrame> read_ply(const std::filesystem::path& file) {
    std::ifstream is(file, std::ios::binary);
    if (!is)
        return make_error(Errc::not_found, file.string() + ": cannot open");
    std::ostringstream ss;
    ss << is.rdbuf();
    return parse_ply(ss.str(), file.string());
}

Result<MeshFrame> parse_ply(const std::string& bytes, const std::string& name) {
    const size_t end = bytes.find("end_header\n");
    if (bytes.rfind("ply\n", 0) != 0)
        return parse_err(name, "not a PLY file (no 'ply' magic)");
    if (end == std::string::npos)
        return parse_err(name, "no end_header");
    std::istringstream header(bytes.substr(0, end));
    std::string line;
    size_t nvert = 0, nface = 0;
    bool format_ok = false;
    std::vector<std::string> vprops;
    std::string current;
    bool face_list_ok = false;
    MeshFrame f;
    cv::Point2i period{0, 0};
    int lineno = 0;
    while (std::getline(header, line)) {
        ++lineno;
        std::istringstream ls(line);
        std::string kw;
        ls >> kw;
        auto bad = [&](const std::string& what) {
            return parse_err(name, "header line " + std::to_string(lineno) + ": " + what);
        };
        if (kw == "ply" || kw.empty() || kw == "obj_info")
            continue;
        if (kw == "format") {
            std::string fmt, ver;
            ls >> fmt >> ver;
            if (fmt != "binary_little_endian" || ver != "1.0")
                return bad("format must be binary_little_endian 1.0");
            format_ok = true;
        } else if (kw == "comment") {
            std::string key;
            ls >> key;
            if (key == "frame_index")
                ls >> f.frame_index;
            if (key == "capture_ns")
                ls >> f.capture_ns;
            if (key == "skincap_period") {
                long long pu = -1, pv = -1;
                ls >> pu >> pv;
                // Twice the coordinate bound: a larger period could never wrap a vertex.
                if (ls.fail() || !grid_period_ok(pu, 2LL * kMaxGridCoord) ||
                    !grid_period_ok(pv, 2LL * kMaxGridCoord))
                    return bad("skincap_period must be two periods, each 0 or 3.." +
                               std::to_string(2 * kMaxGridCoord));
                period = {int(pu), int(pv)};
            }
        } else if (kw == "element") {
            std::string el;
            long long n = -1;
            ls >> el >> n;
            if (n < 0 || n > (1 << 24))
                return bad("element count out of range");
            current = el;
            if (el == "vertex")
                nvert = size_t(n);
            else if (el == "face")
                nface = size_t(n);
            else
                return bad("unknown element '" + el + "'");
        } else if (kw == "property") {
            std::string type;
            ls >> type;
            if (current == "vertex") {
                std::string pname;
                ls >> pname;
                vprops.push_back(type + " " + pname);
            } else if (current == "face") {
                std::string ct, it, pname;
                ls >> ct >> it >> pname;
                if (type != "list" || ct != "uchar" || it != "int" || pname != "vertex_indices")
                    return bad("face property must be 'list uchar int vertex_indices'");
                face_list_ok = true;
            } else {
                return bad("property outside an element");
            }
        } else {
            return bad("unknown keyword '" + kw + "'");
        }
    }
    if (!format_ok)
        return parse_err(name, "no format line");
    const std::vector<std::string> want = {"float x", "float y", "float z",
                                           "int u",   "int v",   "uchar state"};
    if (vprops != want)
        return parse_err(name, "vertex properties must be x y z (float), u v (int), state (uchar)");
    if (nface > 0 && !face_list_ok)
        return parse_err(name, "face element without vertex_indices");

    const size_t vbytes = nvert * 21;
    const char* p = bytes.data() + end + std::strlen("end_header\n");
    const char* const stop = bytes.data() + bytes.size();
    if (size_t(stop - p) < vbytes)
        return parse_err(name, "truncated vertex data");
    auto topo = std::make_shared<MeshTopology>();
    topo->grid_uv.resize(nvert);
    f.pos_mm.resize(nvert);
    f.state.resize(nvert);
    // Corners repeat where their coordinates do, wrapped on a periodic axis.
    std::set<std::pair<int32_t, int32_t>> seen;
    for (size_t i = 0; i < nvert; ++i) {
        float xyz[3];
        int32_t uv[2];
        uint8_t st;
        std::memcpy(xyz, p, 12);
        std::memcpy(uv, p + 12, 8);
        std::memcpy(&st, p + 20, 1);
        p += 21;
        if (st >= kVertexStateCount)
            return parse_err(name, "vertex " + std::to_string(i) + ": state " + std::to_string(st) +
                                       " out of range 0..3");
        if (!std::isfinite(xyz[0]) || !std::isfinite(xyz[1]) || !std::isfinite(xyz[2]))
            return parse_err(name, "vertex " + std::to_string(i) + ": position is not finite");
        // Real lattices are a few hundred corners across; the bound keeps u+-1 from overflowing.
        if (std::abs(uv[0]) > kMaxGridCoord || std::abs(uv[1]) > kMaxGridCoord)
            return parse_err(name,
                             "vertex " + std::to_string(i) + ": grid coordinates out of range");
        const cv::Point2i w = MeshTopology::wrapped({uv[0], uv[1]}, period);
        if (!seen.insert({w.x, w.y}).second)
            return parse_err(name, "vertex " + std::to_string(i) + ": grid coordinates (" +
                                       std::to_string(uv[0]) + "," + std::to_string(uv[1]) +
                                       ") appear twice");
        f.pos_mm[i] = {xyz[0], xyz[1], xyz[2]};
        topo->grid_uv[i] = {uv[0], uv[1]};
        f.state[i] = VertexState(st);
    }
    std::vector<std::array<uint32_t, 4>> quads(nface);
    for (size_t k = 0; k < nface; ++k) {
        if (stop - p < 17)
            return parse_err(name, "truncated face data at face " + std::to_string(k));
        if (uint8_t(*p) != 4)
            return parse_err(name, "face " + std::to_string(k) + " is not a quad");
        int32_t idx[4];
        std::memcpy(idx, p + 1, 16);
        p += 17;
        for (int j = 0; j < 4; ++j) {
            if (idx[j] < 0 || size_t(idx[j]) >= nvert)
                return parse_err(name, "face " + std::to_string(k) + ": vertex index out of range");
            quads[k][j] = uint32_t(idx[j]);
        }
    }
    if (p != stop)
        return parse_err(name, "trailing bytes after the last face");
    // Neighbours follow from the grid and its period; the faces are kept as stored.
    *topo = MeshTopology::from_grid(std::move(topo->grid_uv), period);

    topo->quads = std::move(quads);
    f.topology = std::move(topo);
    f.update_report();
    return f;
}

}  // namespace skincap::core
