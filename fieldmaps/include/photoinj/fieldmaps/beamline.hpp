#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A beamline: field sources summed by the tracker, an aperture profile and named screens.
// Elements are small value structs held in a std::variant and dispatched with std::visit (no virtual calls in the
// tracker's hot loop), as in ImpactX. Each element is a *field source*: field(x, y, z, t) -> (E, B), lab frame, SI.
//
// PUBLIC CONTRACT used by physics/ and tools/: keep these names; add freely.

#include <memory>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <toml++/toml.h>

#include "photoinj/fieldmaps/field.hpp"
#include "photoinj/fieldmaps/rf_cavity.hpp"
#include "photoinj/fieldmaps/solenoid.hpp"
#include "photoinj/fieldmaps/uniform_field.hpp"

namespace photoinj::fieldmaps {

using Element = std::variant<RFCavity, Solenoid, BuckedSolenoid, UniformField>;

/// A screen: beam parameters are taken where the particles cross the plane z = z_m.
struct Screen {
  std::string name;
  double z_m = 0.0;  ///< position from the cathode, m
};

/// Beam-pipe radius against z, piecewise linear between the given nodes; constant beyond the ends.
/// No nodes: no aperture anywhere (infinite radius).
struct Aperture {
  std::vector<double> z_m;           ///< node positions, m, strictly increasing
  std::vector<double> radius_m;      ///< radius at each node, m, > 0
  std::vector<std::string> label;    ///< what each node is (e.g. "gun iris 1"), for loss reports; may be empty
  double radius_at(double z) const;  ///< m; +infinity when there are no nodes
};

struct Beamline {
  std::string name;    ///< "fast", "drift" or the file's stem
  std::string source;  ///< the resolved configuration as TOML text (recorded in every output file)
  std::vector<Element> elements;
  Aperture aperture;
  std::vector<Screen> screens;
  double z_end_m = 8.0;  ///< end of the beamline, m
  /// The file the beamline came from ("" for built-ins), for error messages about its tables.
  std::string source_file;
  /// The field files its elements read (absolute paths): with source_file, the inputs an output must not replace.
  std::vector<std::string> field_files;
  /// Tables of the beamline file that belong to physics/ ([tracking], [space_charge]): kept unparsed here and
  /// parsed (unknown keys rejected) by physics/'s own config structs. Read them through physics_table().
  toml::table physics_tables;
  /// The beamline file as parsed, with source positions (a toml++ copy drops them); shared by copies.
  std::shared_ptr<const toml::table> document;
  /// physics_tables[key] as a table (null if absent); the file's own node, which carries line numbers for error
  /// messages, while it still holds the same values (a caller may have changed physics_tables since).
  const toml::table* physics_table(std::string_view key) const;

  /// Sum of every element's field at (x, y, z) in m and t in s.
  FieldEB field(double x, double y, double z, double t) const;
  /// The same with the RF time factors given per element: rf_cos_sin[2 k], rf_cos_sin[2 k + 1] = cos, sin of
  /// (omega t + phase) of elements[k] when it is an RFCavity (other entries are not read).
  FieldEB field(double x, double y, double z, double t, const double* rf_cos_sin) const;

  /// Relative solenoid strength (1 = the beamline's nominal) applied to every solenoid; bucking coils follow.
  void set_solenoid_scale(double scale);
  double solenoid_scale() const { return solenoid_scale_; }

  /// The screen of that name; throws InputError listing the known names.
  const Screen& screen(const std::string& name) const;

  /// Elements of one type, e.g. beamline.all<RFCavity>().
  template <class T>
  std::vector<T*> all() {
    std::vector<T*> out;
    for (auto& e : elements)
      if (auto* p = std::get_if<T>(&e)) out.push_back(p);
    return out;
  }
  template <class T>
  std::vector<const T*> all() const {
    std::vector<const T*> out;
    for (const auto& e : elements)
      if (const auto* p = std::get_if<T>(&e)) out.push_back(p);
    return out;
  }

 private:
  double solenoid_scale_ = 1.0;
};

/// The FAST injector (cathode to z = 8 m) from the embedded models: no external file needed.
Beamline make_fast_beamline();
/// Free space: no fields, no apertures, screen "end" at 1 m, z_end 10 m.
Beamline make_drift_beamline();
/// "fast", "drift", or a path to a beamline TOML file. Errors name the file, line and key.
/// Schema: docs/physics.md, "Beamline files"; examples: examples/beamlines/fast.toml, examples/beamlines/drift.toml.
Beamline load_beamline(const std::string& name_or_path);
/// A beamline from TOML text; `source_name` names it in errors, relative field-file paths are taken from
/// `base_dir`, and `default_name` is used when the text has no `name`.
Beamline parse_beamline_toml(std::string_view text, const std::string& source_name, const std::string& base_dir = "",
                             const std::string& default_name = "beamline");
/// A beamline from a parsed TOML table (the one place the beamline schema is read; unknown keys rejected). Taken
/// by value: it is kept as Beamline::document, with its source positions.
Beamline build_beamline(toml::table table, const std::string& file, const std::string& base_dir,
                        const std::string& default_name);

}  // namespace photoinj::fieldmaps
