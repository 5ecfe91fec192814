// SPDX-License-Identifier: GPL-3.0-or-later
// Scan files: parsing (one place, ConfigTable rejects unknown keys), grids, the resolved TOML text, point seeds.
#include "photoinj/scans/config.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "photoinj/common/config.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/physics/laser.hpp"
#include "photoinj/physics/laser_shapes.hpp"
#include "photoinj/physics/quasirandom.hpp"

namespace photoinj::scans {

namespace fs = std::filesystem;

std::string format_double(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  char buf[64];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, value);
  std::string s(buf, ptr);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

namespace {

// A TOML basic string: quotes, backslashes and control characters escaped.
std::string toml_quote(const std::string& s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  return out + "\"";
}

std::string toml_strings(const std::vector<std::string>& v) {
  std::string out = "[";
  for (std::size_t i = 0; i < v.size(); ++i) out += (i ? ", " : "") + toml_quote(v[i]);
  return out + "]";
}

std::string toml_grid(const Grid& g) {
  if (g.is_range)
    return "{ start = " + format_double(g.start) + ", stop = " + format_double(g.stop) +
           ", step = " + format_double(g.step) + " }";
  std::string out = "{ values = [";
  for (std::size_t i = 0; i < g.values.size(); ++i) out += (i ? ", " : "") + format_double(g.values[i]);
  return out + "] }";
}

// Expands one axis. A range includes its stop when (stop - start) / step is an integer to within 1e-9 (so that
// 0.5..1.5 in 0.05 steps has 21 values despite binary rounding); values are start + i * step, not accumulated.
Grid parse_grid(ConfigTable& root, const std::string& key, double lo, double hi, bool lo_open) {
  if (!root.contains(key))
    throw InputError(root.where(key) + ": missing required key (a table { start, stop, step } or { values })");
  auto t = root.table(key);
  Grid g;
  if (t->contains("values")) {
    if (t->contains("start") || t->contains("stop") || t->contains("step"))
      t->fail("values", "give either 'values' or 'start'/'stop'/'step', not both");
    g.is_range = false;
    g.values = t->array<double>("values");
    if (g.values.empty()) t->fail("values", "is empty: the scan would have no points");
  } else {
    g.start = t->required<double>("start");
    g.stop = t->required<double>("stop");
    g.step = t->required<double>("step");
    if (!(g.step > 0.0)) t->fail("step", "must be positive (got " + format_double(g.step) + ")");
    if (g.stop < g.start)
      t->fail("stop", "must not be below start (" + format_double(g.stop) + " < " + format_double(g.start) +
                          "): the scan would have no points");
    const double span = (g.stop - g.start) / g.step;
    if (span > 1e7) t->fail("step", "gives more than 10^7 values");
    const auto n = static_cast<std::size_t>(std::floor(span + 1e-9)) + 1;
    g.values.resize(n);
    for (std::size_t i = 0; i < n; ++i) g.values[i] = g.start + static_cast<double>(i) * g.step;
    if (std::abs(g.values.back() - g.stop) <= 1e-9 * g.step) g.values.back() = g.stop;
  }
  for (double v : g.values) {
    if (v > hi || v < lo || (lo_open && v == lo)) {
      std::string range = std::string(lo_open ? "(" : "[") + format_double(lo) + ", " +
                          (std::isinf(hi) ? std::string("inf)") : format_double(hi) + "]");
      t->fail(g.is_range ? "start" : "values", "value " + format_double(v) + " is outside " + range);
    }
  }
  t->finish();
  return g;
}

// A sampled axis: [min, max] (a single number fixes it), inside [lo, hi] (lo excluded when lo_open).
std::pair<double, double> parse_range(ConfigTable& root, const std::string& key, double lo, double hi, bool lo_open) {
  if (!root.contains(key)) throw InputError(root.where(key) + ": missing required key (a range [min, max])");
  if (!root.raw()[key].is_array() && !root.raw()[key].is_number())
    root.fail(key, "in a sampled scan is a range [min, max] (a grid's { start, stop, step } is for a grid scan)");
  std::vector<double> r =
      root.raw()[key].is_array() ? root.array<double>(key) : std::vector<double>{root.required<double>(key)};
  if (r.size() == 1) r.push_back(r[0]);
  if (r.size() != 2) root.fail(key, "must be a range [min, max]");
  if (r[0] > r[1]) root.fail(key, "is a range [min, max]: min must not exceed max");
  for (double v : r)
    if (v > hi || v < lo || (lo_open && v == lo))
      root.fail(key, "value " + format_double(v) + " is outside " + (lo_open ? "(" : "[") + format_double(lo) + ", " +
                         (std::isinf(hi) ? std::string("inf)") : format_double(hi) + "]"));
  return {r[0], r[1]};
}

bool is_builtin_beamline(const std::string& name) { return name == "fast" || name == "drift"; }

std::string absolute_from(const std::string& base_dir, const std::string& path) {
  fs::path p(path);
  if (p.is_absolute() || base_dir.empty()) return fs::absolute(p).lexically_normal().string();
  return fs::absolute(fs::path(base_dir) / p).lexically_normal().string();
}

// Makes the image path of an `image:` spec absolute; other specs are returned unchanged.
std::string resolve_laser(const std::string& spec, const std::string& base_dir) {
  const std::string prefix = "image:";
  if (spec.rfind(prefix, 0) != 0) return spec;
  const std::string rest = spec.substr(prefix.size());
  const std::size_t comma = rest.find(',');
  std::string path = rest.substr(0, comma);
  const std::string options = comma == std::string::npos ? "" : rest.substr(comma);
  if (path.empty() || path[0] == '/') return spec;
  // FILE.h5:/dataset: only the file part is a path on disk.
  std::string inner;
  if (auto colon = path.find(':'); colon != std::string::npos) {
    inner = path.substr(colon);
    path = path.substr(0, colon);
  }
  return prefix + absolute_from(base_dir, path) + inner + options;
}

bool valid_screen_name(const std::string& name) {
  if (name.empty()) return false;
  for (unsigned char c : name)
    if (!(std::isalnum(c) || c == '_' || c == '-' || c == '.')) return false;
  return true;
}

}  // namespace

ScanConfig::Point ScanConfig::point(std::size_t index) const {
  if (index >= n_points()) throw Error("scan point " + std::to_string(index) + " out of range");
  if (is_sampled()) {
    Point p;
    const std::size_t setting = family_count > 0 ? index : index % sampled.count;
    p.phase_deg = sampled.phase_deg[setting];
    p.solenoid = sampled.solenoid[setting];
    p.laser_index = static_cast<int>(family_count > 0 ? lasers.size() - family_count + index / sampled.per_laser
                                                      : index / sampled.count);
    return p;
  }
  const std::size_t ns = solenoid.values.size(), np = phase_deg.values.size();
  Point p;
  p.solenoid = solenoid.values[index % ns];
  p.phase_deg = phase_deg.values[(index / ns) % np];
  p.laser_index = static_cast<int>(index / (ns * np));
  return p;
}

std::string ScanConfig::screen_name(std::size_t i) const {
  const std::string& s = screens.at(i);
  return s.substr(0, s.find('@'));
}

std::string ScanConfig::where(const std::string& key) const {
  auto it = locations.find(key);
  if (it != locations.end()) return it->second;
  return (source_file.empty() ? std::string("scan") : source_file) + ": key '" + key + "'";
}

std::string ScanConfig::resolved_toml() const {
  std::ostringstream os;
  if (!description.empty()) os << "description  = " << toml_quote(description) << "\n";
  os << "beamline     = " << toml_quote(beamline) << "\n"
     << "screens      = " << toml_strings(screens) << "\n"
     << (family_count > 0 && !is_sampled()
             ? "# the last " + std::to_string(family_count) + " lasers: [laser_family] " + family_toml + "\n"
             : std::string());
  // A sampled scan's members are made again from its family's ranges and the design (thousands of specs would
  // not fit the dataset's config attribute); a grid scan's are written out.
  if (is_sampled() && family_count > 0)
    os << "laser_family = { " << family_toml << " }\n";
  else
    os << "lasers       = " << toml_strings(lasers) << "\n";
  os << "particles    = " << particles << "\n"
     << "charge_C     = " << format_double(charge_C) << "\n"
     << "space_charge = " << (space_charge ? "true" : "false") << "\n"
     << "seed         = " << seed << "\n"
     << "min_transmission = " << format_double(min_transmission) << "\n";
  // Written only when set, so that datasets made before the key existed still --resume.
  if (energy_window > 0.0) os << "energy_window = " << format_double(energy_window) << "\n";
  // The quiet start is written; the absence of the key means the pseudo-random sample, the only one before the key
  // existed, so that those datasets still --resume with sampling = "random" and refuse a quiet continuation.
  if (sampling == physics::Sampling::Quiet) os << "sampling     = \"quiet\"\n";
  if (is_sampled()) {
    os << "phase_deg    = [" << format_double(sampled.phase_min_deg) << ", " << format_double(sampled.phase_max_deg)
       << "]\n"
       << "solenoid     = [" << format_double(sampled.solenoid_min) << ", " << format_double(sampled.solenoid_max)
       << "]\n"
       << "[sampled]\n"
       << "count     = " << sampled.count << "\n"
       << "method    = \"" << to_string(sampled.method) << "\"\n"
       << "seed      = " << sampled.seed << "\n";
    if (family_count > 0) os << "per_laser = " << sampled.per_laser << "\n";
  } else {
    os << "phase_deg    = " << toml_grid(phase_deg) << "\n"
       << "solenoid     = " << toml_grid(solenoid) << "\n";
  }
  os << "[image]\n"
     << "size_px = " << image.size_px << "\n"
     << "fov_m   = " << format_double(image.fov_m) << "\n";
  return os.str();
}

ScanConfig parse_scan_text(std::string_view text, const std::string& source_name, const std::string& base_dir) {
  const toml::table table = parse_toml_string(text, source_name);
  ConfigTable root(table, source_name);
  ScanConfig c;
  c.source_file = source_name;
  for (const char* key :
       {"beamline", "screens", "lasers", "particles", "charge_C", "space_charge", "seed", "phase_deg", "solenoid",
        "image", "min_transmission", "description", "energy_window", "sampling", "laser_family", "sampled"})
    c.locations[key] = root.where(key);

  c.description = root.get<std::string>("description", "");

  c.beamline = root.get<std::string>("beamline", "fast");
  if (c.beamline.empty()) root.fail("beamline", "must not be empty (a built-in name: fast, drift; or a file)");
  if (!is_builtin_beamline(c.beamline)) {
    c.beamline = absolute_from(base_dir, c.beamline);
    if (!fs::is_regular_file(c.beamline))
      root.fail("beamline", "'" + c.beamline + "' is neither a built-in beamline (fast, drift) nor a readable file");
  }

  if (!root.contains("screens"))
    throw InputError(root.where("screens") + ": missing required key (e.g. [\"gun_exit\"])");
  c.screens = root.array<std::string>("screens");
  if (c.screens.empty()) root.fail("screens", "is empty: a scan records at least one screen");
  std::set<std::string> seen;
  for (std::size_t i = 0; i < c.screens.size(); ++i) {
    const std::string name = c.screen_name(i);
    if (!valid_screen_name(name))
      root.fail("screens", "'" + c.screens[i] + "': a screen name is letters, digits, '_', '-' or '.'");
    if (!seen.insert(name).second) root.fail("screens", "screen '" + name + "' is listed twice");
  }

  const bool has_family = root.contains("laser_family");
  const bool sampled = root.contains("sampled");
  if (sampled) {
    auto t = *root.table("sampled");
    const std::int64_t count = t.required<std::int64_t>("count");
    if (count < 1 || count > 10000000) t.fail("count", "must be in [1, 10^7]");
    c.sampled.count = static_cast<std::size_t>(count);
    c.sampled.method = parse_sample_method(t.get<std::string>("method", "lhs"), t.where("method"));
    const std::int64_t sseed = t.get<std::int64_t>("seed", 1);
    if (sseed < 0) t.fail("seed", "must not be negative");
    c.sampled.seed = static_cast<std::uint64_t>(sseed);
    if (t.contains("per_laser") && !has_family)
      t.fail("per_laser", "applies to a [laser_family] (with a list of lasers every laser gets every setting)");
    const std::int64_t per = t.get<std::int64_t>("per_laser", 1);
    if (per < 1 || per > count) t.fail("per_laser", "must be in [1, count]");
    c.sampled.per_laser = static_cast<std::size_t>(per);
    t.finish();
    if (has_family && root.contains("lasers"))
      root.fail("lasers", "a sampled scan takes either a list of lasers or a [laser_family], not both");
  }
  if (!root.contains("lasers") && !has_family)
    throw InputError(root.where("lasers") + ": missing required key (or a [laser_family] table)");
  const auto lasers = root.contains("lasers") ? root.array<std::string>("lasers") : std::vector<std::string>{};
  if (lasers.empty() && !has_family) root.fail("lasers", "is empty: the scan would have no points");
  for (std::size_t i = 0; i < lasers.size(); ++i) {
    const std::string spec = resolve_laser(lasers[i], base_dir);
    physics::LaserSpec parsed;
    try {
      parsed = physics::LaserSpec::parse(spec);
    } catch (const InputError& e) {
      root.fail("lasers", "lasers[" + std::to_string(i) + "] '" + lasers[i] + "': " + e.what());
    }
    if (parsed.kind == physics::LaserSpec::Kind::Image && !fs::is_regular_file(parsed.image_path))
      root.fail("lasers", "lasers[" + std::to_string(i) + "] '" + lasers[i] + "': image file '" + parsed.image_path +
                              "' not found");
    c.lasers.push_back(spec);
  }
  if (has_family) {
    // A seeded family of measured-like spots (physics/laser_shapes.hpp): count, seed, and [min, max] per parameter
    // (a single number fixes it). Its members are appended to the lasers as `shaped:` specs.
    auto fam = *root.table("laser_family");
    physics::LaserFamily f;
    if (sampled) {
      if (fam.contains("count"))
        fam.fail("count", "in a sampled scan the members are [sampled] count / per_laser (rounded up): leave it out");
      f.count = (c.sampled.count + c.sampled.per_laser - 1) / c.sampled.per_laser;
      if (f.count > 100000)
        root.fail("sampled", "count / per_laser gives " + std::to_string(f.count) +
                                 " family members, more than 100000 (raise per_laser)");
    } else {
      const std::int64_t count = fam.required<std::int64_t>("count");
      if (count < 1 || count > 100000) fam.fail("count", "must be in [1, 100000]");
      f.count = static_cast<std::size_t>(count);
    }
    const std::int64_t fseed = fam.get<std::int64_t>("seed", 1);
    if (fseed < 0) fam.fail("seed", "must not be negative");
    f.seed = static_cast<std::uint64_t>(fseed);
    std::ostringstream ft;
    if (!sampled) ft << "count = " << f.count << ", ";
    ft << "seed = " << f.seed;
    for (const std::string& key : physics::family_keys()) {
      if (!fam.contains(key)) continue;
      std::vector<double> r;
      if (fam.raw()[key].is_array()) {
        r = fam.array<double>(key);
      } else {
        r = {fam.required<double>(key)};
      }
      if (r.size() == 1) r.push_back(r[0]);
      if (r.size() != 2) fam.fail(key, "must be a number or a range [min, max]");
      if (r[0] > r[1]) fam.fail(key, "is a range [min, max]: min must not exceed max");
      f.ranges[key] = {r[0], r[1]};
      ft << ", " << key << " = [" << format_double(r[0]) << ", " << format_double(r[1]) << "]";
    }
    if (fam.contains("pixel_um")) {
      const double pixel_um = fam.required<double>("pixel_um");
      if (!(pixel_um >= 1.0 && pixel_um <= 1000.0))
        fam.fail("pixel_um", "is the members' raster pixel: in [1, 1000] um");
      f.pixel_m = pixel_um * 1e-6;
      ft << ", pixel_um = " << format_double(pixel_um);
    }
    if (fam.contains("log_scale")) {
      for (const std::string& key : fam.array<std::string>("log_scale")) {
        if (!fam.contains(key))
          fam.fail("log_scale", "'" + key + "' is drawn in the logarithm, so it needs a range [min, max] here");
        f.log_scale.insert(key);
      }
      std::string list;
      for (const std::string& key : f.log_scale) list += (list.empty() ? "\"" : ", \"") + key + "\"";
      ft << ", log_scale = [" << list << "]";
    }
    fam.finish();  // an unknown range key names its line
    std::vector<physics::ShapedLaser> members;
    try {
      if (sampled) {
        // Each member a point of a design over the family's coordinates (laser_shapes.hpp, kFamilyDimensions),
        // independent of the settings' design (another seed).
        physics::LaserFamily check = f;
        check.count = 0;
        (void)physics::draw_family(check, root.where("laser_family"));  // the ranges' checks
        constexpr std::size_t D = physics::kFamilyDimensions;
        const std::vector<double> u =
            sample_design(c.sampled.method, f.count, D, physics::splitmix64(c.sampled.seed ^ 0xfa3117ull));
        for (std::size_t k = 0; k < f.count; ++k) {
          std::array<double, D> uk;
          std::copy(u.begin() + static_cast<std::ptrdiff_t>(k * D),
                    u.begin() + static_cast<std::ptrdiff_t>((k + 1) * D), uk.begin());
          members.push_back(physics::family_member(f, k, uk));
        }
      } else {
        members = physics::draw_family(f, root.where("laser_family"));
      }
    } catch (const InputError& e) {
      throw InputError(std::string(e.what()));
    }
    for (std::size_t k = 0; k < members.size(); ++k) {
      const std::string spec = members[k].spec();
      try {
        (void)physics::LaserSpec::parse(spec);  // a member must be a spot the parser takes back
      } catch (const InputError& e) {
        root.fail("laser_family",
                  "member " + std::to_string(k) + ": " + e.what() + " (narrow the range that produced it)");
      }
      c.lasers.push_back(spec);
    }
    c.family_count = members.size();
    c.family_toml = ft.str();
  }

  c.particles = root.get<std::int64_t>("particles", 5000);
  if (c.particles < 1) root.fail("particles", "must be at least 1");
  c.charge_C = root.get<double>("charge_C", 1e-9);
  if (c.charge_C < 0.0) root.fail("charge_C", "is the bunch charge magnitude, C: must not be negative");
  c.space_charge = root.get<bool>("space_charge", true);
  const std::int64_t seed = root.get<std::int64_t>("seed", 1);
  if (seed < 0) root.fail("seed", "must not be negative");
  c.seed = static_cast<std::uint64_t>(seed);
  if (auto sampling = root.optional<std::string>("sampling")) {
    if (*sampling != "quiet" && *sampling != "random")
      root.fail("sampling", "must be \"quiet\" or \"random\", got \"" + *sampling + "\"");
    c.sampling = physics::parse_sampling(*sampling, c.where("sampling"));
  } else {
    c.sampling = physics::TrackingConfig::from_beamline(fieldmaps::load_beamline(c.beamline)).emission.sampling;
  }
  c.min_transmission = root.get<double>("min_transmission", 0.2);
  if (c.min_transmission < 0.0 || c.min_transmission > 1.0)
    root.fail("min_transmission", "is a fraction of the launched particles: must be in [0, 1]");

  c.energy_window = root.get<double>("energy_window", 0.0);
  if (!(c.energy_window >= 0.0 && c.energy_window < 1.0))
    root.fail("energy_window", "is the screens' relative energy acceptance: must be in [0, 1) (0 = off)");
  constexpr double inf = std::numeric_limits<double>::infinity();
  if (sampled) {
    const auto [pmin, pmax] = parse_range(root, "phase_deg", -180.0, 180.0, false);
    const auto [smin, smax] = parse_range(root, "solenoid", 0.0, inf, true);
    c.sampled.phase_min_deg = pmin;
    c.sampled.phase_max_deg = pmax;
    c.sampled.solenoid_min = smin;
    c.sampled.solenoid_max = smax;
    const std::vector<double> u = sample_design(c.sampled.method, c.sampled.count, 2, c.sampled.seed);
    for (std::size_t i = 0; i < c.sampled.count; ++i) {
      c.sampled.phase_deg.push_back(pmin + u[2 * i] * (pmax - pmin));
      c.sampled.solenoid.push_back(smin + u[2 * i + 1] * (smax - smin));
    }
    // The axes recorded in the dataset (/grid): the distinct drawn values, ascending.
    for (auto [grid, drawn] :
         {std::pair{&c.phase_deg, &c.sampled.phase_deg}, std::pair{&c.solenoid, &c.sampled.solenoid}}) {
      grid->is_range = false;
      grid->values = *drawn;
      std::sort(grid->values.begin(), grid->values.end());
      grid->values.erase(std::unique(grid->values.begin(), grid->values.end()), grid->values.end());
    }
  } else {
    c.phase_deg = parse_grid(root, "phase_deg", -180.0, 180.0, false);
    c.solenoid = parse_grid(root, "solenoid", 0.0, inf, true);
  }

  if (auto img = root.table("image")) {
    const std::int64_t size = img->get<std::int64_t>("size_px", 64);
    if (size < 4 || size > kMaxImageSize) img->fail("size_px", "must be in [4, " + std::to_string(kMaxImageSize) + "]");
    c.image.size_px = static_cast<int>(size);
    c.image.fov_m = img->get<double>("fov_m", 4e-3);
    if (!(c.image.fov_m > 0.0)) img->fail("fov_m", "is the image's full width on the cathode, m: must be positive");
    img->finish();
  }
  root.finish();
  return c;
}

ScanConfig parse_scan_file(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw InputError(path + ": scan file not found");
  // Read the text ourselves so that errors name the path exactly as the user gave it.
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot read scan file");
  std::ostringstream text;
  text << in.rdbuf();
  const std::string base = fs::absolute(fs::path(path)).parent_path().string();
  return parse_scan_text(text.str(), path, base);
}

std::uint64_t point_seed(std::uint64_t scan_seed, std::size_t index) {
  // SplitMix64: state advances by the golden-ratio increment; the output is the state passed through the
  // finalizer of MurmurHash3-like mixing (Steele, Lea, Flood, OOPSLA 2014).
  std::uint64_t z = scan_seed + (static_cast<std::uint64_t>(index) + 1) * 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z = z ^ (z >> 31);
  return z & 0x7FFFFFFFFFFFFFFFULL;
}

physics::TrackSettings track_settings(const ScanConfig& config, std::size_t index) {
  const ScanConfig::Point p = config.point(index);
  physics::TrackSettings s;
  s.phase_deg = p.phase_deg;
  s.solenoid = p.solenoid;
  s.laser = config.lasers.at(static_cast<std::size_t>(p.laser_index));
  s.particles = static_cast<std::size_t>(config.particles);
  s.charge_C = config.charge_C;
  s.seed = point_seed(config.seed, index);
  s.sampling = config.sampling;
  s.space_charge = config.space_charge;
  s.screens = config.screens;
  s.energy_window = config.energy_window;
  return s;
}

}  // namespace photoinj::scans
