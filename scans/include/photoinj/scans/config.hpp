#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A scan file (docs/formats.md, "Scan file"): the tracker settings whose points make a dataset. A grid scan's points
// are lasers x phases x solenoids, laser slowest, solenoid fastest; a sampled scan ([sampled]) draws its settings
// from a space-filling design over the phase and solenoid ranges (and a laser family's parameters, each point or
// each few points its own member). Parsed in one place with ConfigTable, so
// an unknown key is an InputError naming the file, line and key.

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "photoinj/physics/simulation.hpp"
#include "photoinj/scans/design.hpp"

namespace photoinj::scans {

/// One scanned axis: either { start, stop, step } (stop included) or { values = [...] }.
struct Grid {
  bool is_range = true;  ///< true: given as start/stop/step; false: as an explicit list
  double start = 0.0, stop = 0.0, step = 0.0;
  std::vector<double> values;  ///< the expanded axis, in scan order
};

/// The largest `[image] size_px` of a scan (and of a dataset's /images that photoinj reads).
inline constexpr int kMaxImageSize = 4096;

/// The virtual-cathode image every laser distribution is rendered to (what the CNN sees).
struct ImageSettings {
  int size_px = 64;     ///< square image, pixels per side
  double fov_m = 4e-3;  ///< full width of the image on the cathode, m
};

struct ScanConfig {
  std::string source_file;           ///< the scan file as given ("" when parsed from text)
  std::string beamline = "fast";     ///< built-in name, or a beamline file made absolute
  std::vector<std::string> screens;  ///< screen names (or NAME@Z) recorded at every point
  std::vector<std::string> lasers;   ///< laser specs; relative image paths made absolute; then the family's members
  /// The [laser_family] table as written (count, seed, ranges), "" without one; its members are the last
  /// `family_count` entries of `lasers`, as `shaped:` specs that hold every parameter (physics/laser_shapes.hpp).
  std::string family_toml;
  std::size_t family_count = 0;
  std::int64_t particles = 5000;  ///< macroparticles launched per point
  double charge_C = 1e-9;         ///< bunch charge magnitude, C
  bool space_charge = true;
  std::uint64_t seed = 1;  ///< scan seed; point i uses point_seed(seed, i)
  Grid phase_deg;          ///< gun phase from crest, deg (sampled: the distinct drawn values, ascending)
  Grid solenoid;           ///< relative solenoid strength (1 = nominal) (sampled: likewise)
  ImageSettings image;
  /// Added key: the paper's filter, the minimum fraction of launched particles a point must transmit to be used
  /// in training and in `describe` (default 0.2: the paper's minimum N_p of about 1000 of 5000). Never deletes data.
  double min_transmission = 0.2;
  std::string description;  ///< added key: free text recorded in the dataset
  /// Added key: the screens' relative energy acceptance (physics::TrackSettings::energy_window), in [0, 1);
  /// 0 (default) = the whole transmitted beam.
  double energy_window = 0.0;
  /// Added key: the cathode sample, "quiet" or "random" (physics::Sampling); default: the beamline's [tracking]
  /// sampling (quiet unless it says otherwise). In the resolved config "quiet" is written and "random" is the
  /// key's absence (the sample of datasets made before the key existed).
  physics::Sampling sampling = physics::Sampling::Quiet;

  /// A sampled scan (the [sampled] table): the settings drawn from a design (design.hpp) over the ranges
  /// phase_deg = [min, max] and solenoid = [min, max] instead of a grid. With a [laser_family], the scan has `count`
  /// points and every `per_laser` consecutive points share one member, whose parameters are drawn from a design of
  /// their own (ceil(count / per_laser) members, each a point of that design over the family's ranges); with a list
  /// of lasers, every laser gets the same `count` settings (points = lasers x count, laser slowest).
  struct Sampled {
    std::size_t count = 0;  ///< 0: a grid scan
    SampleMethod method = SampleMethod::LatinHypercube;
    std::uint64_t seed = 1;  ///< of the designs (the settings' and the members')
    std::size_t per_laser = 1;
    double phase_min_deg = 0.0, phase_max_deg = 0.0, solenoid_min = 0.0, solenoid_max = 0.0;
    std::vector<double> phase_deg, solenoid;  ///< the drawn settings, `count` each, in point order
  };
  Sampled sampled;
  bool is_sampled() const { return sampled.count > 0; }

  struct Point {
    int laser_index = 0;
    double phase_deg = 0.0;
    double solenoid = 1.0;
  };
  std::size_t n_points() const {
    if (is_sampled()) return family_count > 0 ? sampled.count : lasers.size() * sampled.count;
    return lasers.size() * phase_deg.values.size() * solenoid.values.size();
  }
  /// Settings of point `index` (a grid: laser slowest, solenoid fastest; sampled: see Sampled).
  Point point(std::size_t index) const;

  /// The group name of screen i in the dataset (the NAME of NAME@Z).
  std::string screen_name(std::size_t i) const;

  /// The resolved scan as TOML text: every key explicit (defaults filled in), paths absolute; parsing it again
  /// gives the same config. Stored in the dataset (root attribute `config`) and compared by `--resume`.
  std::string resolved_toml() const;

  /// "FILE:LINE:COL: key 'K'" of a key of the scan file, for errors found after parsing (e.g. an unknown screen).
  std::string where(const std::string& key) const;
  std::map<std::string, std::string> locations;  ///< key -> where(key), filled by the parser
};

/// Parses a scan file; relative paths in it (beamline file, image files) are relative to the file's directory.
ScanConfig parse_scan_file(const std::string& path);
/// Parses scan TOML text; `source_name` names it in errors, `base_dir` anchors relative paths.
ScanConfig parse_scan_text(std::string_view text, const std::string& source_name, const std::string& base_dir);

/// SplitMix64 (Steele, Lea & Flood 2014; the generator recommended for seeding by Vigna): the (index+1)-th
/// output of a SplitMix64 stream started at `scan_seed`, top bit cleared so it is also a valid int64.
/// Each point's random stream depends only on (scan seed, point index), never on threads, shards or ranks.
std::uint64_t point_seed(std::uint64_t scan_seed, std::size_t index);

/// The tracker settings of one point.
physics::TrackSettings track_settings(const ScanConfig& config, std::size_t index);

/// Shortest text that reads back as exactly `value` (std::to_chars), with ".0" added to integral values.
std::string format_double(double value);

}  // namespace photoinj::scans
