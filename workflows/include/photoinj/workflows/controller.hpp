#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// What `photoinj train-controller` and `photoinj control` need beyond the surrogate library's controller
// (surrogate/controller.hpp): the members of a scan file's [laser_family] (as many as asked, with another seed
// when asked) and their images as a model sees them.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "photoinj/surrogate/model.hpp"

namespace photoinj::workflows {

/// Members of a scan file's laser family.
struct FamilyMembers {
  std::vector<std::string> specs;  ///< `shaped:` specs, member 0 first
  std::uint64_t seed = 0;          ///< the family seed they were drawn with
  std::string sha256;              ///< of the scan file's bytes
};

/// The first `count` members of the [laser_family] of the scan file `path` (count 0: as many as the file draws),
/// drawn as the scan draws them (scans::parse_scan_file), with the family seed replaced by `seed` when given. A grid
/// scan's member k depends only on (seed, k), so asking for more members than the file's `count` extends its list;
/// a sampled scan's members are the points of one design, so asking for another number (or seed: [sampled] seed is
/// replaced too) draws another design. InputError naming `option` and the file for a file without a family or a
/// count out of range.
FamilyMembers family_members(const std::string& path, std::size_t count, std::optional<std::uint64_t> seed,
                             const std::string& option = "--family");

/// Each spec rendered as render_for_model renders it (the scan's own image at the model's size and field of view),
/// in parallel over specs.
std::vector<std::vector<float>> render_all_for_model(const surrogate::Model& model, const std::string& model_path,
                                                     const std::vector<std::string>& specs);

}  // namespace photoinj::workflows
