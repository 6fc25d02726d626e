// SPDX-License-Identifier: Apache-2.0
// Mesh frames as PLY files (binary little-endian): the output of `skincap reconstruct` and
// `skincap recv`, and the input of `skincap export` and `skincap stream`.
//   vertex: float x, y, z [mm, left-camera frame]; int u, v (grid coordinates); uchar state (0..3)
//   face:   list uchar int vertex_indices (quads)
// Header comments carry the frame index and capture time, and for a topology closed on itself
// (MeshTopology::period, a sleeve's seam) `comment skincap_period U V`; without it, open.
// Hand-written: Debian 12 packages no C++ PLY library, and the format is fixed and small.
#pragma once

#include <filesystem>

#include "skincap/core/base/mesh.hpp"
#include "skincap/core/base/result.hpp"

namespace skincap::core {

// Writes atomically (temporary file renamed into place): a reader never sees half a frame.
Status write_ply(const std::filesystem::path& file, const MeshFrame& frame);

// Reads a file written by write_ply (or any PLY with the same elements and properties).
Result<MeshFrame> read_ply(const std::filesystem::path& file);

// Parses PLY bytes already in memory; `name` appears in error messages.
Result<MeshFrame> parse_ply(const std::string& bytes, const std::string& name);

}  // namespace skincap::core
