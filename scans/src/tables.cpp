// SPDX-License-Identifier: GPL-3.0-or-later
// merge and describe (see tables.hpp).
#include "photoinj/scans/tables.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include "photoinj/common/error.hpp"
#include "photoinj/scans/journal.hpp"
#include "photoinj/scans/scan.hpp"

namespace photoinj::scans {

namespace {
bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::bit_cast<std::uint64_t>(a[i]) != std::bit_cast<std::uint64_t>(b[i])) return false;
  return true;
}
// Two records of one point agree when status, message and every output agree bit for bit (wall time excepted).
bool same_result(const PointRecord& a, const PointRecord& b) {
  return a.status == b.status && a.error == b.error && same_bits(a.values, b.values) &&
         std::bit_cast<std::uint64_t>(a.crest_phase_deg) == std::bit_cast<std::uint64_t>(b.crest_phase_deg);
}
}  // namespace

Dataset merge_datasets(const std::vector<std::string>& paths, std::size_t* not_run) {
  if (paths.empty()) throw InputError("merge: no input files given");
  std::vector<Dataset> in;
  for (const auto& p : paths) {
    std::error_code ec;
    if (std::filesystem::exists(Journal::path_for(p), ec))
      throw InputError(p + ": unfinished (its journal " + Journal::path_for(p) +
                       " exists: the scan was interrupted or is still running); finish it with "
                       "`photoinj scan SCAN.toml --out " + p + " --shard I/N --resume` first");
    in.push_back(read_dataset(p));
    if (in.size() > 1) {
      const Dataset& a = in.front();
      const Dataset& b = in.back();
      if (b.config != a.config)
        throw InputError(p + ": made from another scan config than " + paths.front() + " (" +
                         first_difference(a.config, b.config) + ")");
      if (b.images != a.images || b.n_points() != a.n_points() || b.screens != a.screens)
        throw InputError(p + ": its images, points or screens differ from " + paths.front() +
                         " although the configs agree (an image file changed between the runs?)");
    }
  }
  Dataset out = in.front();
  out.shard.clear();
  std::vector<int> source(out.n_points(), -1);
  for (std::size_t k = 0; k < in.size(); ++k) {
    for (std::size_t i = 0; i < out.n_points(); ++i) {
      if (in[k].status[i] == kNotRun) continue;
      const PointRecord r = record_at(in[k], i);
      if (source[i] >= 0) {
        if (!same_result(record_at(in[static_cast<std::size_t>(source[i])], i), r))
          throw InputError(paths[k] + ": point " + std::to_string(i) + " differs from the same point in " +
                           paths[static_cast<std::size_t>(source[i])]);
        continue;
      }
      source[i] = static_cast<int>(k);
      apply(out, r);
    }
  }
  if (not_run) *not_run = out.count(kNotRun);
  return out;
}

Table1 table1(const Dataset& ds, const std::string& file, std::vector<std::string> keys) {
  if (keys.empty()) keys = physics::surrogate_keys();
  Table1 t;
  t.file = file;
  t.points = ds.n_points();
  t.done = ds.count(kDone);
  t.failed = ds.count(kFailed);
  t.not_run = ds.count(kNotRun);
  t.particles = ds.particles;
  t.min_transmission = ds.min_transmission;
  t.keys = keys;
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  for (const auto& screen : ds.screens) {
    ScreenTable s;
    s.screen = screen;
    for (const auto& key : keys) {
      if (!ds.outputs.at(screen).count(key)) throw InputError(file + ": no parameter '" + key + "' at " + screen);
      s.ranges[key] = {nan, nan};
    }
    for (std::size_t i = 0; i < ds.n_points(); ++i) {
      if (!passes_filter(ds, screen, i)) continue;
      ++s.passed;
      for (const auto& key : keys) {
        const double v = ds.outputs.at(screen).at(key)[i];
        if (!std::isfinite(v)) continue;
        auto& r = s.ranges[key];
        r.max = std::isnan(r.max) ? v : std::max(r.max, v);
        r.min = std::isnan(r.min) ? v : std::min(r.min, v);
      }
    }
    t.screens.push_back(std::move(s));
  }
  return t;
}

std::string format_table1(const Table1& t) {
  std::ostringstream os;
  os << t.file << ": " << t.points << " points: " << t.done << " done, " << t.failed << " failed, " << t.not_run
     << " not run\n";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g%%", 100.0 * t.min_transmission);
  os << "filter: done and n_particles >= " << buf << " of the " << t.particles << " launched (the paper's)\n";
  auto cell = [](const std::string& s) {
    std::string c = s;
    if (c.size() < 14) c += std::string(14 - c.size(), ' ');
    return c + " ";
  };
  auto num = [](double v) {
    char b[32];
    if (std::isnan(v)) return std::string("-");
    std::snprintf(b, sizeof b, "%.4g", v);
    return std::string(b);
  };
  os << cell("param.");
  for (const auto& s : t.screens) os << cell("max " + s.screen) << cell("min " + s.screen);
  os << "\n";
  for (const auto& key : t.keys) {
    os << cell(key);
    for (const auto& s : t.screens) os << cell(num(s.ranges.at(key).max)) << cell(num(s.ranges.at(key).min));
    os << "\n";
  }
  os << cell("passed");
  for (const auto& s : t.screens) os << cell(std::to_string(s.passed)) << cell("");
  os << "\n";
  return os.str();
}

nlohmann::json table1_json(const Table1& t) {
  nlohmann::json j;
  j["file"] = t.file;
  j["points"] = t.points;
  j["done"] = t.done;
  j["failed"] = t.failed;
  j["not_run"] = t.not_run;
  j["particles"] = t.particles;
  j["min_transmission"] = t.min_transmission;
  j["screens"] = nlohmann::json::object();
  for (const auto& s : t.screens) {
    nlohmann::json js;
    js["passed"] = s.passed;
    for (const auto& key : t.keys) {
      const auto& r = s.ranges.at(key);
      js[key]["max"] = std::isnan(r.max) ? nlohmann::json(nullptr) : nlohmann::json(r.max);
      js[key]["min"] = std::isnan(r.min) ? nlohmann::json(nullptr) : nlohmann::json(r.min);
    }
    j["screens"][s.screen] = js;
  }
  return j;
}

}  // namespace photoinj::scans
