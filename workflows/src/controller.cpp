// SPDX-License-Identifier: GPL-3.0-or-later
// A scan file's laser family, drawn with another count or seed, and its images for a model (controller.hpp).
#include "photoinj/workflows/controller.hpp"

#include <filesystem>
#include <sstream>

#include "photoinj/common/config.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/scans/config.hpp"
#include "photoinj/workflows/optimize.hpp"

namespace photoinj::workflows {

FamilyMembers family_members(const std::string& path, std::size_t count, std::optional<std::uint64_t> seed,
                             const std::string& option) {
  const std::string where = option + " " + path;
  if (!std::filesystem::is_regular_file(path)) throw InputError(where + ": scan file not found");
  toml::table t = parse_toml_file(path);
  toml::table* fam = t["laser_family"].as_table();
  if (!fam) throw InputError(where + ": the scan file has no [laser_family] table");
  if (count > 100000) throw InputError(where + ": " + std::to_string(count) + " members asked, more than 100000");
  toml::table* sampled = t["sampled"].as_table();
  // The file's own key values are replaced in the parsed table, which is then parsed as the scan parses it: the
  // members are exactly the scan's for the same count and seed.
  if (count > 0) {
    if (sampled) {
      const std::int64_t per = sampled->get("per_laser") ? sampled->get("per_laser")->value_or<std::int64_t>(1) : 1;
      sampled->insert_or_assign("count", static_cast<std::int64_t>(count) * per);
    } else {
      fam->insert_or_assign("count", static_cast<std::int64_t>(count));
    }
  }
  if (seed) {
    fam->insert_or_assign("seed", static_cast<std::int64_t>(*seed));
    if (sampled) sampled->insert_or_assign("seed", static_cast<std::int64_t>(*seed));
  }
  std::ostringstream text;
  text << t;
  const std::string base = std::filesystem::absolute(std::filesystem::path(path)).parent_path().string();
  const scans::ScanConfig c = scans::parse_scan_text(text.str(), path, base);
  FamilyMembers m;
  const std::size_t n = count > 0 ? std::min(count, c.family_count) : c.family_count;
  m.specs.assign(c.lasers.end() - static_cast<std::ptrdiff_t>(c.family_count),
                 c.lasers.end() - static_cast<std::ptrdiff_t>(c.family_count - n));
  const std::int64_t fseed = (*fam)["seed"].value_or<std::int64_t>(1);
  m.seed = static_cast<std::uint64_t>(fseed);
  m.sha256 = surrogate::sha256_file(path);
  return m;
}

std::vector<std::vector<float>> render_all_for_model(const surrogate::Model& model, const std::string& model_path,
                                                     const std::vector<std::string>& specs) {
  std::vector<std::vector<float>> images(specs.size());
  std::vector<std::string> errors(specs.size());
  const long n = static_cast<long>(specs.size());
#pragma omp parallel for schedule(dynamic, 1)
  for (long i = 0; i < n; ++i) {
    try {
      images[static_cast<std::size_t>(i)] = render_for_model(model, model_path, specs[static_cast<std::size_t>(i)]);
    } catch (const std::exception& e) {
      errors[static_cast<std::size_t>(i)] = e.what();
    }
  }
  for (std::size_t i = 0; i < errors.size(); ++i)
    if (!errors[i].empty()) throw InputError(specs[i] + ": " + errors[i]);
  return images;
}

}  // namespace photoinj::workflows
