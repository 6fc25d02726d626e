// SPDX-License-Identifier: Apache-2.0
// Everything that can throw here (std::filesystem, streams) comes back as an Error naming the file.
#include "skincap/core/io/file.hpp"

#include <fstream>
#include <system_error>

namespace skincap::core {

namespace fs = std::filesystem;

Result<std::string> read_file(const fs::path& file, size_t max_bytes) {
    const std::string name = file.string();
    std::error_code ec;
    const fs::file_status st = fs::status(file, ec);
    if (st.type() == fs::file_type::not_found)
        return make_error(Errc::not_found, name + ": no such file");
    if (ec)
        return make_error(Errc::io_error, name + ": " + ec.message());
    if (!fs::is_regular_file(st))
        return make_error(Errc::io_error, name + ": not a regular file");
    std::ifstream in(file, std::ios::binary);
    if (!in)
        return make_error(Errc::io_error, name + ": cannot be opened for reading");
    std::string out;
    char chunk[1 << 16];
    while (in.read(chunk, sizeof chunk) || in.gcount() > 0) {
        out.append(chunk, static_cast<size_t>(in.gcount()));
        if (out.size() > max_bytes) {
            return make_error(Errc::parse_error, name + ": larger than the limit of " +
                                                     std::to_string(max_bytes) + " bytes");
        }
    }
    if (in.bad())
        return make_error(Errc::io_error, name + ": read failed");
    return out;
}

Status write_file(const fs::path& file, std::string_view bytes) {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    if (!out)
        return make_error(Errc::io_error, file.string() + ": cannot be opened for writing");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (out.fail())
        return make_error(Errc::io_error, file.string() + ": write failed");
    return {};
}

Status write_file_atomically(const fs::path& file, std::string_view bytes) {
    fs::path tmp = file;
    tmp += ".tmp";
    if (Status s = write_file(tmp, bytes); !s)
        return s;
    std::error_code ec;
    fs::rename(tmp, file, ec);
    if (ec) {
        std::error_code ignored;
        fs::remove(tmp, ignored);
        return make_error(Errc::io_error, file.string() + ": cannot rename " + tmp.string() +
                                              " into place: " + ec.message());
    }
    return {};
}

}  // namespace skincap::core
