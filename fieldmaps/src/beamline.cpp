// SPDX-License-Identifier: GPL-3.0-or-later
// Beamline: the sum of element fields, apertures, screens, and the beamline-file reader (schema in
// docs/physics.md, "Beamline files").
#include "photoinj/fieldmaps/beamline.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <set>
#include <sstream>
#include <type_traits>

#include "photoinj/common/config.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/astra_io.hpp"
#include "photoinj/fieldmaps/builtin_beamlines.hpp"
#include "photoinj/fieldmaps/fast_models.hpp"

namespace photoinj::fieldmaps {

double Aperture::radius_at(double z) const {
  if (z_m.empty()) return std::numeric_limits<double>::infinity();
  if (z <= z_m.front()) return radius_m.front();
  if (z >= z_m.back()) return radius_m.back();
  const auto it = std::upper_bound(z_m.begin(), z_m.end(), z);
  const std::size_t i = static_cast<std::size_t>(it - z_m.begin());  // z_m[i-1] <= z < z_m[i]
  const double w = (z - z_m[i - 1]) / (z_m[i] - z_m[i - 1]);
  return radius_m[i - 1] + w * (radius_m[i] - radius_m[i - 1]);
}

FieldEB Beamline::field(double x, double y, double z, double t) const {
  FieldEB sum;
  for (const Element& e : elements) {
    std::visit(
        [&](const auto& el) {
          if (z >= el.z_min() && z <= el.z_max()) sum += el.field(x, y, z, t);
        },
        e);
  }
  return sum;
}

FieldEB Beamline::field(double x, double y, double z, double t, const double* rf_cos_sin) const {
  FieldEB sum;
  for (std::size_t k = 0; k < elements.size(); ++k) {
    std::visit(
        [&](const auto& el) {
          if (!(z >= el.z_min() && z <= el.z_max())) return;
          if constexpr (std::is_same_v<std::decay_t<decltype(el)>, RFCavity>)
            sum += el.field_phased(x, y, z, rf_cos_sin[2 * k], rf_cos_sin[2 * k + 1]);
          else
            sum += el.field(x, y, z, t);
        },
        elements[k]);
  }
  return sum;
}

void Beamline::set_solenoid_scale(double scale) {
  if (!std::isfinite(scale)) {
    std::ostringstream os;
    os << "solenoid strength " << scale << " must be finite";
    throw InputError(os.str());
  }
  for (auto* s : all<Solenoid>()) s->scale = scale;
  for (auto* s : all<BuckedSolenoid>()) {
    s->scale = scale;
    s->update_currents();
  }
  solenoid_scale_ = scale;
}

const Screen& Beamline::screen(const std::string& name) const {
  for (const auto& s : screens)
    if (s.name == name) return s;
  std::string known;
  for (const auto& s : screens) known += (known.empty() ? "" : ", ") + s.name;
  throw InputError("beamline '" + this->name + "': no screen '" + name +
                   "' (known: " + (known.empty() ? "none" : known) + ")");
}

Beamline make_fast_beamline() {
  return parse_beamline_toml(builtin_fast_toml(), "<built-in beamline fast>", "", "fast");
}

const toml::table* Beamline::physics_table(std::string_view key) const {
  const toml::table* current = physics_tables[key].as_table();
  if (!current) return nullptr;
  if (document)
    if (const toml::table* original = (*document)[key].as_table(); original && *original == *current) return original;
  return current;
}

Beamline make_drift_beamline() {
  return parse_beamline_toml(builtin_drift_toml(), "<built-in beamline drift>", "", "drift");
}

Beamline load_beamline(const std::string& name_or_path) {
  if (name_or_path == "fast") return make_fast_beamline();
  if (name_or_path == "drift") return make_drift_beamline();
  namespace fs = std::filesystem;
  if (!fs::exists(name_or_path))
    throw InputError("beamline '" + name_or_path + "': no such file and not a built-in name (fast, drift)");
  toml::table t = parse_toml_file(name_or_path);
  const fs::path p(name_or_path);
  Beamline b = build_beamline(std::move(t), name_or_path, p.parent_path().string(), p.stem().string());
  b.source_file = name_or_path;
  return b;
}

Beamline parse_beamline_toml(std::string_view text, const std::string& source_name, const std::string& base_dir,
                             const std::string& default_name) {
  toml::table t = parse_toml_string(text, source_name);
  return build_beamline(std::move(t), source_name, base_dir, default_name);
}

namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(9);
  os << v;
  return os.str();
}

double positive(ConfigTable& c, std::string_view key, double v) {
  if (!(v > 0.0)) c.fail(key, "must be > 0, got " + fmt(v));
  return v;
}
double non_negative(ConfigTable& c, std::string_view key, double v) {
  if (!(v >= 0.0)) c.fail(key, "must be >= 0, got " + fmt(v));
  return v;
}

/// The on-axis profile of an element: exactly one of `model` (embedded) or `file` (+ `format`, `knot_spacing_m`).
AxisProfile read_profile(ConfigTable& c, const std::string& base_dir, const std::vector<std::string>& models,
                         toml::table& resolved) {
  const auto model = c.optional<std::string>("model");
  const auto file = c.optional<std::string>("file");
  const auto format = c.optional<std::string>("format");
  const auto knots = c.optional<double>("knot_spacing_m");
  if (model && file) c.fail("file", "give either 'model' or 'file', not both");
  if (model) {
    if (format) c.fail("format", "only with 'file'");
    if (knots) c.fail("knot_spacing_m", "only with 'file'");
    if (std::find(models.begin(), models.end(), *model) == models.end()) {
      std::string known;
      for (const auto& m : models) known += (known.empty() ? "" : ", ") + m;
      c.fail("model", "unknown model '" + *model + "' for this element type (known: " + known + ")");
    }
    resolved.insert_or_assign("model", *model);
    return embedded_profile(*model);
  }
  if (!file) c.fail("model", "give 'model' (embedded: e.g. " + models.front() + ") or 'file' (an ASTRA 1D map)");
  const std::string fmt_name = format.value_or("astra");
  if (fmt_name != "astra") c.fail("format", "unknown format '" + fmt_name + "' (known: astra)");
  double h = 0.0;
  if (knots) h = non_negative(c, "knot_spacing_m", *knots);
  namespace fs = std::filesystem;
  fs::path p(*file);
  if (p.is_relative() && !base_dir.empty()) p = fs::path(base_dir) / p;
  if (!fs::exists(p)) c.fail("file", "field file '" + p.string() + "' does not exist");
  const std::string abs = fs::absolute(p).lexically_normal().string();
  resolved.insert_or_assign("file", abs);
  resolved.insert_or_assign("format", fmt_name);
  if (knots) resolved.insert_or_assign("knot_spacing_m", h);
  return load_astra_profile(abs, h);
}

ThickCoil read_coil(ConfigTable c, toml::table& resolved) {
  ThickCoil k;
  k.r_inner_m = positive(c, "r_inner_m", c.required<double>("r_inner_m"));
  k.r_outer_m = positive(c, "r_outer_m", c.required<double>("r_outer_m"));
  if (!(k.r_outer_m > k.r_inner_m)) c.fail("r_outer_m", "must exceed r_inner_m = " + fmt(k.r_inner_m));
  k.length_m = positive(c, "length_m", c.required<double>("length_m"));
  k.z_center_m = c.required<double>("z_center_m");
  k.turns = positive(c, "turns", c.get<double>("turns", 1.0));
  c.finish();
  resolved.insert_or_assign("r_inner_m", k.r_inner_m);
  resolved.insert_or_assign("r_outer_m", k.r_outer_m);
  resolved.insert_or_assign("length_m", k.length_m);
  resolved.insert_or_assign("z_center_m", k.z_center_m);
  resolved.insert_or_assign("turns", k.turns);
  return k;
}

toml::array vec3(const Eigen::Vector3d& v) { return toml::array{v.x(), v.y(), v.z()}; }

Eigen::Vector3d read_vec3(ConfigTable& c, std::string_view key) {
  if (!c.contains(key)) {
    (void)c.optional<double>(key);  // mark as read
    return Eigen::Vector3d::Zero();
  }
  const std::vector<double> v = c.array<double>(key);
  if (v.size() != 3) c.fail(key, "must be an array of 3 numbers [x, y, z], got " + std::to_string(v.size()));
  return {v[0], v[1], v[2]};
}

Element read_element(ConfigTable& c, const std::string& base_dir, toml::table& r) {
  const std::string name = c.required<std::string>("name");
  const std::string type = c.required<std::string>("type");
  r.insert_or_assign("name", name);
  r.insert_or_assign("type", type);
  if (type == "rf_cavity") {
    RFCavity cav;
    cav.name = name;
    cav.profile = read_profile(c, base_dir, {"fast_gun", "tesla_9cell"}, r);
    cav.z_origin_m = c.get<double>("origin_m", 0.0);
    cav.frequency_Hz = positive(c, "frequency_Hz", c.required<double>("frequency_Hz"));
    cav.peak_field_V_per_m = non_negative(c, "peak_V_per_m", c.required<double>("peak_V_per_m"));
    const double phase_deg = c.get<double>("phase_deg", 0.0);
    const double offset_deg = c.get<double>("crest_offset_deg", 0.0);
    cav.phase_rad = deg_to_rad(phase_deg);
    cav.crest_offset_rad = deg_to_rad(offset_deg);
    cav.autophase = c.get<bool>("autophase", true);
    r.insert_or_assign("origin_m", cav.z_origin_m);
    r.insert_or_assign("frequency_Hz", cav.frequency_Hz);
    r.insert_or_assign("peak_V_per_m", cav.peak_field_V_per_m);
    r.insert_or_assign("phase_deg", phase_deg);
    r.insert_or_assign("crest_offset_deg", offset_deg);
    r.insert_or_assign("autophase", cav.autophase);
    return cav;
  }
  if (type == "solenoid") {
    Solenoid s;
    s.name = name;
    s.profile = read_profile(c, base_dir, {"fast_bucked_solenoid_axis"}, r);
    s.z_origin_m = c.get<double>("origin_m", 0.0);
    s.peak_T = non_negative(c, "peak_T", c.required<double>("peak_T"));
    r.insert_or_assign("origin_m", s.z_origin_m);
    r.insert_or_assign("peak_T", s.peak_T);
    return s;
  }
  if (type == "bucked_solenoid") {
    BuckedSolenoid s;
    const auto model = c.optional<std::string>("model");
    auto main = c.table("main");
    auto bucking = c.table("bucking");
    if (model) {
      if (*model != "fast_bucked_solenoid")
        c.fail("model", "unknown model '" + *model + "' (known: fast_bucked_solenoid)");
      if (main) c.fail("main", "give either 'model' or the coil tables 'main' and 'bucking', not both");
      if (bucking) c.fail("bucking", "give either 'model' or the coil tables 'main' and 'bucking', not both");
      s = fast_bucked_solenoid();
    } else {
      if (!main || !bucking)
        c.fail(main ? "bucking" : "main",
               "a bucked solenoid needs 'model = \"fast_bucked_solenoid\"' or both coil tables 'main' and 'bucking'");
    }
    toml::table rm, rb;
    if (main) s.main = read_coil(*main, rm);
    if (bucking) s.bucking = read_coil(*bucking, rb);
    s.name = name;
    s.peak_T = non_negative(c, "peak_T", c.get<double>("peak_T", s.peak_T));
    s.z_cathode_m = c.get<double>("z_cathode_m", s.z_cathode_m);
    s.z_begin_m = c.get<double>("z_begin_m", s.z_begin_m);
    s.z_end_m = c.get<double>("z_end_m", s.z_end_m);
    if (!(s.z_end_m > s.z_begin_m)) c.fail("z_end_m", "must exceed z_begin_m = " + fmt(s.z_begin_m));
    if (s.z_cathode_m < s.z_begin_m || s.z_cathode_m > s.z_end_m)
      c.fail("z_cathode_m", "must lie in [z_begin_m, z_end_m]");
    s.scale = 1.0;
    try {
      s.update_currents();
    } catch (const InputError& e) {
      c.fail("type", e.what());
    }
    auto coil_table = [](const ThickCoil& k) {
      return toml::table{{"r_inner_m", k.r_inner_m},
                         {"r_outer_m", k.r_outer_m},
                         {"length_m", k.length_m},
                         {"z_center_m", k.z_center_m},
                         {"turns", k.turns}};
    };
    if (model) r.insert_or_assign("model", *model);
    r.insert_or_assign("peak_T", s.peak_T);
    r.insert_or_assign("z_cathode_m", s.z_cathode_m);
    r.insert_or_assign("z_begin_m", s.z_begin_m);
    r.insert_or_assign("z_end_m", s.z_end_m);
    if (!model) {
      r.insert_or_assign("main", coil_table(s.main));
      r.insert_or_assign("bucking", coil_table(s.bucking));
    }
    return s;
  }
  if (type == "uniform") {
    UniformField u;
    u.name = name;
    u.E_V_per_m = read_vec3(c, "E_V_per_m");
    u.B_T = read_vec3(c, "B_T");
    u.z_begin_m = c.get<double>("z_begin_m", -std::numeric_limits<double>::infinity());
    u.z_end_m = c.get<double>("z_end_m", std::numeric_limits<double>::infinity());
    if (!(u.z_end_m > u.z_begin_m)) c.fail("z_end_m", "must exceed z_begin_m = " + fmt(u.z_begin_m));
    r.insert_or_assign("E_V_per_m", vec3(u.E_V_per_m));
    r.insert_or_assign("B_T", vec3(u.B_T));
    if (std::isfinite(u.z_begin_m)) r.insert_or_assign("z_begin_m", u.z_begin_m);
    if (std::isfinite(u.z_end_m)) r.insert_or_assign("z_end_m", u.z_end_m);
    return u;
  }
  c.fail("type", "unknown element type '" + type + "' (known: rf_cavity, solenoid, bucked_solenoid, uniform)");
}

}  // namespace

Beamline build_beamline(toml::table table, const std::string& file, const std::string& base_dir,
                        const std::string& default_name) {
  ConfigTable root(table, file);
  Beamline b;
  toml::table resolved;
  b.name = root.get<std::string>("name", default_name);
  b.z_end_m = positive(root, "z_end_m", root.get<double>("z_end_m", 8.0));
  const auto description = root.optional<std::string>("description");
  resolved.insert_or_assign("name", b.name);
  if (description) resolved.insert_or_assign("description", *description);
  resolved.insert_or_assign("z_end_m", b.z_end_m);

  std::set<std::string> names;
  toml::array rel;
  for (ConfigTable& e : root.tables("element")) {
    toml::table r;
    Element el = read_element(e, base_dir, r);
    e.finish();
    const std::string nm = std::visit([](const auto& x) { return x.name; }, el);
    if (!names.insert(nm).second) e.fail("name", "element name '" + nm + "' is used twice");
    b.elements.push_back(std::move(el));
    if (auto f = r["file"].value<std::string>()) b.field_files.push_back(*f);
    rel.push_back(std::move(r));
  }
  if (!rel.empty()) resolved.insert_or_assign("element", std::move(rel));

  toml::array rs;
  for (ConfigTable& s : root.tables("screen")) {
    Screen sc;
    sc.name = s.required<std::string>("name");
    sc.z_m = s.required<double>("z_m");
    if (sc.name.empty()) s.fail("name", "must not be empty");
    if (!(sc.z_m > 0.0 && sc.z_m <= b.z_end_m))
      s.fail("z_m", "screen at " + fmt(sc.z_m) + " m must lie in (0, z_end_m = " + fmt(b.z_end_m) + "]");
    for (const auto& o : b.screens)
      if (o.name == sc.name) s.fail("name", "screen name '" + sc.name + "' is used twice");
    s.finish();
    rs.push_back(toml::table{{"name", sc.name}, {"z_m", sc.z_m}});
    b.screens.push_back(sc);
  }
  if (!rs.empty()) resolved.insert_or_assign("screen", std::move(rs));

  toml::array ra;
  std::vector<ConfigTable> nodes;
  if (auto ap = root.table("aperture")) {
    nodes = ap->tables("nodes");
    ap->finish();
  }
  for (ConfigTable& a : nodes) {
    const double z = a.required<double>("z_m");
    const double r = positive(a, "radius_m", a.required<double>("radius_m"));
    const std::string label = a.get<std::string>("label", "");
    if (!b.aperture.z_m.empty() && !(z > b.aperture.z_m.back()))
      a.fail("z_m", "aperture nodes must have strictly increasing z (" + fmt(z) + " after " +
                        fmt(b.aperture.z_m.back()) + ")");
    a.finish();
    b.aperture.z_m.push_back(z);
    b.aperture.radius_m.push_back(r);
    b.aperture.label.push_back(label);
    toml::table t{{"z_m", z}, {"radius_m", r}};
    if (!label.empty()) t.insert("label", label);
    ra.push_back(std::move(t));
  }
  if (!ra.empty()) resolved.insert_or_assign("aperture", toml::table{{"nodes", std::move(ra)}});

  for (const char* key : {"tracking", "space_charge"}) {
    if (root.contains(key)) {
      const auto sub = root.table(key);  // marks the key read; errors if it is not a table
      b.physics_tables.insert_or_assign(key, sub->raw());
      resolved.insert_or_assign(key, sub->raw());
    }
  }
  root.finish();

  std::ostringstream os;
  os << "# resolved beamline '" << b.name << "' from " << file << "\n" << resolved << "\n";
  b.source = os.str();
  b.document = std::make_shared<const toml::table>(std::move(table));  // a move keeps the source positions
  return b;
}

}  // namespace photoinj::fieldmaps
