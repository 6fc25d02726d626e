// SPDX-License-Identifier: Apache-2.0
#include "vertex_storage.hpp"

#include "skincap/core/io/file.hpp"

namespace skincap::core::detail {

Status save_storage(const std::filesystem::path& file,
                    const std::function<void(cv::FileStorage&)>& fill) {
    std::string text;
    try {
        cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                       cv::FileStorage::FORMAT_YAML);
        fill(fs);
        text = fs.releaseAndGetString();
    } catch (const cv::Exception& e) {
        return make_error(Errc::io_error, file.string() + ": " + e.what());
    }
    return write_file_atomically(file, text);
}

Status open_storage(const std::filesystem::path& file, std::initializer_list<const char*> keys,
                    cv::FileStorage& fs) {
    const std::string name = file.string();
    if (!std::filesystem::is_regular_file(file))
        return make_error(Errc::not_found, name + ": no such file");
    if (!fs.open(name, cv::FileStorage::READ))
        return make_error(Errc::parse_error, name + ": cannot parse");
    for (const char* k : keys)
        if (fs[k].empty())
            return make_error(Errc::parse_error, name + ": missing key '" + k + "'");
    return {};
}

}  // namespace skincap::core::detail
