// SPDX-License-Identifier: Apache-2.0
// Rig and target skeleton files: OpenCV FileStorage YAML (the take format's YAML rules, through the
// same open_yaml), every key checked, unknown keys refused so that a typo is not silently ignored.
#include "skincap/core/anim/rig.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <set>

#include "skincap/core/io/file.hpp"
#include "skincap/core/io/yaml.hpp"

namespace skincap::core {

namespace {

constexpr size_t kMaxJoints = 256;

Status only_keys(const cv::FileNode& map, const std::string& file, const std::string& where,
                 std::initializer_list<const char*> allowed) {
    if (!map.isMap())
        return key_error(file, where, "must be a mapping");
    for (const std::string& k : map.keys()) {
        if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return k == a; })) {
            std::string list;
            for (const char* a : allowed)
                list += std::string(list.empty() ? "" : ", ") + a;
            return key_error(file, where.empty() ? k : where + "." + k,
                             "is not a known key (known: " + list + ")");
        }
    }
    return {};
}

// BVH and the animation packages take names without spaces; keep to a portable set.
Result<std::string> name_value(const cv::FileNode& n, const std::string& file,
                               const std::string& key) {
    if (!n.isString())
        return key_error(file, key, "must be a string");
    const std::string s = n.string();
    if (s.empty() || s.size() > 64)
        return key_error(file, key, "must be 1 to 64 characters");
    for (char c : s) {
        const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
                        (c >= '0' && c <= '9') || c == '_' || c == '-' || c == '.';
        if (!ok)
            return key_error(file, key, "'" + s + "' may hold only letters, digits, '_', '-', '.'");
    }
    return s;
}

Result<std::vector<double>> numbers(const cv::FileNode& n, const std::string& file,
                                    const std::string& key, size_t count, bool integers) {
    if (!n.isSeq() || n.size() != count)
        return key_error(file, key, "must be a sequence of " + std::to_string(count) + " numbers");
    std::vector<double> out;
    for (size_t i = 0; i < count; ++i) {
        const cv::FileNode e = n[int(i)];
        if (integers) {
            auto v = yaml_int(e, file, key, -1000000, 1000000);
            if (!v)
                return v.error();
            out.push_back(double(*v));
        } else {
            auto v = yaml_real(e, file, key);
            if (!v)
                return v.error();
            out.push_back(*v);
        }
    }
    return out;
}

Result<std::vector<std::string>> names(const cv::FileNode& n, const std::string& file,
                                       const std::string& key) {
    if (!n.isSeq())
        return key_error(file, key, "must be a sequence of joint names");
    std::vector<std::string> out;
    for (size_t i = 0; i < n.size(); ++i) {
        auto s = name_value(n[int(i)], file, key);
        if (!s)
            return s.error();
        out.push_back(*s);
    }
    return out;
}

Result<Rig> parse_rig_storage(const cv::FileStorage& storage, const std::string& file) {
    const cv::FileNode root = storage.root();
    if (Status s = only_keys(root, file, "", {"name", "joints"}); !s)
        return s.error();
    Rig rig;
    if (!root["name"].empty()) {
        auto n = name_value(root["name"], file, "name");
        if (!n)
            return n.error();
        rig.name = *n;
    }
    const cv::FileNode joints = root["joints"];
    if (joints.empty() && !joints.isSeq())
        return make_error(Errc::not_found, file + ": key 'joints' is missing");
    if (!joints.isSeq() || joints.size() == 0 || joints.size() > kMaxJoints)
        return key_error(file, "joints",
                         "must be a sequence of 1 to " + std::to_string(kMaxJoints) + " joints");
    std::vector<RigJoint> in;
    for (size_t i = 0; i < joints.size(); ++i) {
        const cv::FileNode j = joints[int(i)];
        const std::string where = "joints[" + std::to_string(i) + "]";
        if (Status s = only_keys(j, file, where, {"name", "parent", "uv", "pixel"}); !s)
            return s.error();
        RigJoint rj;
        if (j["name"].empty())
            return make_error(Errc::not_found, file + ": key '" + where + ".name' is missing");
        auto n = name_value(j["name"], file, where + ".name");
        if (!n)
            return n.error();
        rj.name = *n;
        const std::string at = "joints." + rj.name;  // later messages name the joint
        if (!j["parent"].empty()) {
            auto p = name_value(j["parent"], file, at + ".parent");
            if (!p)
                return p.error();
            rj.parent = *p;
        }
        const bool has_uv = !j["uv"].empty(), has_px = !j["pixel"].empty();
        if (has_uv == has_px)
            return key_error(file, at, "needs exactly one of 'uv' and 'pixel'");
        if (has_uv) {
            auto v = numbers(j["uv"], file, at + ".uv", 2, true);
            if (!v)
                return v.error();
            rj.uv = {int((*v)[0]), int((*v)[1])};
        } else {
            auto v = numbers(j["pixel"], file, at + ".pixel", 2, false);
            if (!v)
                return v.error();
            if ((*v)[0] < 0 || (*v)[1] < 0 || (*v)[0] > 65535 || (*v)[1] > 65535)
                return key_error(file, at + ".pixel", "must lie in 0..65535 [px]");
            rj.by_pixel = true;
            rj.pixel_px = {(*v)[0], (*v)[1]};
        }
        for (const RigJoint& o : in)
            if (o.name == rj.name)
                return key_error(file, where + ".name", "'" + rj.name + "' is named twice");
        in.push_back(std::move(rj));
    }
    // Parents must exist, one root, no cycles; order parents first (stable).
    size_t roots = 0;
    for (const RigJoint& j : in) {
        if (j.parent.empty()) {
            ++roots;
            continue;
        }
        if (std::none_of(in.begin(), in.end(),
                         [&](const RigJoint& o) { return o.name == j.parent; }))
            return key_error(file, "joints." + j.name + ".parent",
                             "'" + j.parent + "' is not a joint of the rig");
    }
    if (roots != 1)
        return key_error(file, "joints",
                         "must have exactly one root (a joint without 'parent'), found " +
                             std::to_string(roots));
    std::vector<uint8_t> placed(in.size(), 0);
    while (rig.joints.size() < in.size()) {
        bool progress = false;
        for (size_t i = 0; i < in.size(); ++i) {
            if (placed[i])
                continue;
            int parent = -1;
            for (size_t k = 0; k < rig.joints.size(); ++k)
                if (rig.joints[k].name == in[i].parent)
                    parent = int(k);
            if (!in[i].parent.empty() && parent < 0)
                continue;
            placed[i] = 1;
            in[i].parent_index = parent;
            rig.joints.push_back(in[i]);
            progress = true;
        }
        if (!progress) {
            for (size_t i = 0; i < in.size(); ++i)
                if (!placed[i])
                    return key_error(file, "joints." + in[i].name + ".parent",
                                     "makes a cycle (a joint is its own ancestor)");
        }
    }
    return rig;
}

Result<TargetSkeleton> parse_target_storage(const cv::FileStorage& storage,
                                            const std::string& file) {
    const cv::FileNode root = storage.root();
    if (Status s = only_keys(root, file, "", {"joints", "register", "scale"}); !s)
        return s.error();
    const cv::FileNode joints = root["joints"];
    if (joints.empty() && !joints.isMap())
        return make_error(Errc::not_found, file + ": key 'joints' is missing");
    if (!joints.isMap() || joints.size() == 0 || joints.size() > kMaxJoints)
        return key_error(file, "joints", "must map joint names to [x, y, z] positions [mm]");
    TargetSkeleton t;
    for (const std::string& k : joints.keys()) {
        const std::string key = "joints." + k;
        if (k.empty() || k.size() > 64)
            return key_error(file, key, "must be 1 to 64 characters");
        auto v = numbers(joints[k], file, key, 3, false);
        if (!v)
            return v.error();
        t.names.push_back(k);
        t.pos_mm.emplace_back((*v)[0], (*v)[1], (*v)[2]);
    }
    auto known = [&](const std::string& n) {
        return std::find(t.names.begin(), t.names.end(), n) != t.names.end();
    };
    if (!root["register"].empty()) {
        auto r = names(root["register"], file, "register");
        if (!r)
            return r.error();
        t.register_names = *r;
    } else {
        for (size_t i = 0; i < std::min<size_t>(3, t.names.size()); ++i)
            t.register_names.push_back(t.names[i]);
    }
    if (t.register_names.size() < 3)
        return key_error(file, "register",
                         "needs at least 3 joints (the file has " +
                             std::to_string(t.register_names.size()) + ")");
    std::set<std::string> seen;
    for (const std::string& n : t.register_names) {
        if (!known(n))
            return key_error(file, "register", "'" + n + "' is not in 'joints'");
        if (!seen.insert(n).second)
            return key_error(file, "register", "'" + n + "' is named twice");
    }
    if (!root["scale"].empty()) {
        auto s = names(root["scale"], file, "scale");
        if (!s)
            return s.error();
        if (s->size() != 2)
            return key_error(file, "scale", "must name exactly 2 joints");
        t.scale_from = (*s)[0];
        t.scale_to = (*s)[1];
    } else {
        // Paper 7.2: the second and third registration joints give the scale.
        t.scale_from = t.register_names[1];
        t.scale_to = t.register_names[2];
    }
    for (const std::string* n : {&t.scale_from, &t.scale_to})
        if (!known(*n))
            return key_error(file, "scale", "'" + *n + "' is not in 'joints'");
    if (t.scale_from == t.scale_to)
        return key_error(file, "scale", "must name two different joints");
    return t;
}

template <class T, class F>
Result<T> parse_yaml(std::string_view text, const std::string& file, F&& f) {
    try {
        cv::FileStorage storage;
        if (Status s = open_yaml(text, file, storage); !s)
            return s.error();
        return f(storage, file);
    } catch (const cv::Exception& e) {
        return make_error(Errc::parse_error, file + ": " + cv_error_text(e));
    } catch (const std::exception& e) {
        return make_error(Errc::parse_error, file + ": " + e.what());
    }
}

}  // namespace

Result<Rig> parse_rig(std::string_view text, const std::string& file) {
    return parse_yaml<Rig>(text, file, parse_rig_storage);
}

Result<Rig> read_rig(const std::filesystem::path& file) {
    auto text = read_file(file, kMaxYamlBytes);
    if (!text)
        return text.error();
    return parse_rig(*text, file.string());
}

Result<TargetSkeleton> parse_target_skeleton(std::string_view text, const std::string& file) {
    return parse_yaml<TargetSkeleton>(text, file, parse_target_storage);
}

Result<TargetSkeleton> read_target_skeleton(const std::filesystem::path& file) {
    auto text = read_file(file, kMaxYamlBytes);
    if (!text)
        return text.error();
    return parse_target_skeleton(*text, file.string());
}

}  // namespace skincap::core
