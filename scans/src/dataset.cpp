// SPDX-License-Identifier: GPL-3.0-or-later
// The scan dataset in memory and on disk. On disk it is only ever replaced whole (write to a temporary file, fsync,
// rename): HDF5 1.10 has no journaling, and a process killed in the middle of an in-place H5Dwrite or H5Fflush can
// leave a file h5py cannot open. A rename is atomic in POSIX, so readers see either the old or the new snapshot.
#include "photoinj/scans/dataset.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "photoinj/common/config.hpp"
#include "photoinj/common/dataset_layout.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/common/version.hpp"

namespace photoinj::scans {

namespace L = photoinj::dataset_layout;

namespace fs = std::filesystem;
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

std::size_t values_per_screen() { return 2 + physics::beam_parameter_keys().size(); }

std::size_t Dataset::count(std::int8_t s) const {
  std::size_t n = 0;
  for (auto v : status) n += (v == s);
  return n;
}

PointRecord record_of(const ScanConfig& config, std::size_t index, const physics::TrackResult& result) {
  PointRecord r;
  r.index = index;
  r.status = kDone;
  r.wall_s = result.wall_s;
  r.crest_phase_deg = result.crest_phase_deg;
  const auto& keys = physics::beam_parameter_keys();
  r.values.assign(config.screens.size() * values_per_screen(), kNaN);
  for (std::size_t s = 0; s < config.screens.size(); ++s) {
    const std::string name = config.screen_name(s);
    double* v = &r.values[s * values_per_screen()];
    if (auto it = result.reference_energy_MeV.find(name); it != result.reference_energy_MeV.end()) v[0] = it->second;
    bool found = false;
    for (const auto& p : result.screens) {
      if (p.name != name) continue;
      found = true;
      v[1] = p.z_m;
      for (std::size_t k = 0; k < keys.size(); ++k) v[2 + k] = physics::parameter(p, keys[k]);
    }
    if (!found) throw Error("the tracker's result has no screen '" + name + "'");
  }
  return r;
}

PointRecord failed_record(const ScanConfig& config, std::size_t index, const std::string& message) {
  PointRecord r;
  r.index = index;
  r.status = kFailed;
  r.error = message.empty() ? std::string("unknown error") : message;
  r.wall_s = kNaN;
  r.crest_phase_deg = kNaN;
  r.values.assign(config.screens.size() * values_per_screen(), kNaN);
  return r;
}

Dataset make_dataset(const ScanConfig& config, const std::vector<std::vector<float>>& images,
                     const std::string& shard) {
  Dataset ds;
  ds.photoinj_version = version();
  ds.config = config.resolved_toml();
  ds.seed = config.seed;
  ds.particles = config.particles;
  ds.min_transmission = config.min_transmission;
  ds.energy_window = config.energy_window;
  ds.shard = shard;
  ds.lasers = config.lasers;
  ds.image_size_px = config.image.size_px;
  ds.image_fov_m = config.image.fov_m;
  const std::size_t pixels = static_cast<std::size_t>(config.image.size_px) * config.image.size_px;
  if (images.size() != config.lasers.size()) throw Error("make_dataset: one image per laser expected");
  for (const auto& img : images) {
    if (img.size() != pixels) throw Error("make_dataset: image of the wrong size");
    ds.images.insert(ds.images.end(), img.begin(), img.end());
  }
  ds.grid_phase_deg = config.phase_deg.values;
  ds.grid_solenoid = config.solenoid.values;
  for (std::size_t s = 0; s < config.screens.size(); ++s) ds.screens.push_back(config.screen_name(s));
  const std::size_t n = config.n_points();
  ds.laser_index.resize(n);
  ds.phase_deg.resize(n);
  ds.solenoid.resize(n);
  ds.point_seed.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto p = config.point(i);
    ds.laser_index[i] = p.laser_index;
    ds.phase_deg[i] = p.phase_deg;
    ds.solenoid[i] = p.solenoid;
    ds.point_seed[i] = point_seed(config.seed, i);
  }
  ds.status.assign(n, kNotRun);
  ds.error.assign(n, "");
  ds.wall_s.assign(n, kNaN);
  ds.crest_phase_deg.assign(n, kNaN);
  for (const auto& screen : ds.screens) {
    for (const auto& key : physics::beam_parameter_keys()) ds.outputs[screen][key].assign(n, kNaN);
    ds.reference_energy_MeV[screen].assign(n, kNaN);
    ds.screen_z_m[screen] = kNaN;
  }
  return ds;
}

void apply(Dataset& ds, const PointRecord& r) {
  if (r.index >= ds.n_points()) throw Error("point " + std::to_string(r.index) + " is outside the dataset");
  // A record of a journal written before the centroid keys holds the first kLegacyBeamParameterCount of them.
  const std::size_t per = r.values.size() == ds.screens.size() * (2 + physics::kLegacyBeamParameterCount)
                              ? 2 + physics::kLegacyBeamParameterCount
                              : values_per_screen();
  if (r.values.size() != ds.screens.size() * per)
    throw Error("point " + std::to_string(r.index) + ": record has the wrong number of values");
  const std::size_t i = r.index;
  ds.status[i] = r.status;
  ds.error[i] = r.error;
  ds.wall_s[i] = r.wall_s;
  ds.crest_phase_deg[i] = r.crest_phase_deg;
  const auto& keys = physics::beam_parameter_keys();
  for (std::size_t s = 0; s < ds.screens.size(); ++s) {
    const std::string& screen = ds.screens[s];
    const double* v = &r.values[s * per];
    ds.reference_energy_MeV[screen][i] = v[0];
    if (std::isnan(ds.screen_z_m[screen]) && !std::isnan(v[1])) ds.screen_z_m[screen] = v[1];
    for (std::size_t k = 0; k < keys.size(); ++k) ds.outputs[screen][keys[k]][i] = 2 + k < per ? v[2 + k] : kNaN;
  }
}

PointRecord record_at(const Dataset& ds, std::size_t i) {
  PointRecord r;
  r.index = i;
  r.status = ds.status.at(i);
  r.error = ds.error.at(i);
  r.wall_s = ds.wall_s.at(i);
  r.crest_phase_deg = ds.crest_phase_deg.at(i);
  const auto& keys = physics::beam_parameter_keys();
  for (const auto& screen : ds.screens) {
    r.values.push_back(ds.reference_energy_MeV.at(screen).at(i));
    r.values.push_back(r.status == kDone ? ds.screen_z_m.at(screen) : kNaN);
    for (const auto& key : keys) r.values.push_back(ds.outputs.at(screen).at(key).at(i));
  }
  return r;
}

namespace {

/// The attributes `unit` and `description` on the dataset at `path` (dataset_layout.hpp).
void describe(hid_t f, const std::string& path, const L::Description& d) {
  if (!d.unit) return;
  h5::Handle ds = h5::open_dataset(f, path);
  h5::set_attr(ds, "unit", std::string(d.unit));
  h5::set_attr(ds, "description", std::string(d.text));
  ds.close();
}

void write_contents(const std::string& tmp, const Dataset& ds) {
  h5::Handle f = h5::create_file(tmp);
  h5::set_attr(f, "photoinj_version", ds.photoinj_version);
  h5::set_attr(f, "config", ds.config);
  h5::set_attr(f, "seed", static_cast<std::int64_t>(ds.seed));
  h5::set_attr(f, "particles", ds.particles);
  h5::set_attr(f, "min_transmission", ds.min_transmission);
  h5::set_attr(f, "energy_window", ds.energy_window);
  h5::set_attr(f, "description",
               std::string("photoinj scan dataset: one point per (laser, phase, solenoid); beam parameters per screen "
                           "in /outputs, SI units named in each key and in each dataset's `unit` attribute; points "
                           "pass the surrogate's training filter when n_particles >= min_transmission x particles"));
  if (!ds.shard.empty()) h5::set_attr(f, "shard", ds.shard);
  if (!ds.combined_from.empty()) h5::set_attr(f, "combined_from", ds.combined_from);

  h5::write_strings(f, L::kLasers, ds.lasers);
  const auto L = static_cast<hsize_t>(ds.lasers.size());
  const auto H = static_cast<hsize_t>(ds.image_size_px);
  // One chunk per image, shuffled and deflated: a sampled scan holds an image per point (a 64 x 64 float image is
  // 16 KiB raw).
  h5::write_compressed<float>(f, L::kImages, ds.images.data(), {L, H, H}, {1, H, H});
  {
    h5::Handle img = h5::open_dataset(f, L::kImages);
    h5::set_attr(img, "fov_m", ds.image_fov_m);
    h5::set_attr(img, "pixel_m", ds.image_size_px > 0 ? ds.image_fov_m / ds.image_size_px : 0.0);
    h5::set_attr(img, "size_px", static_cast<std::int64_t>(ds.image_size_px));
    img.close();
  }
  h5::write<double>(f, L::kGridPhase, ds.grid_phase_deg);
  h5::write<double>(f, L::kGridSolenoid, ds.grid_solenoid);
  h5::write_strings(f, L::kScreens, ds.screens);

  h5::write<std::int32_t>(f, L::kPointLaserIndex, ds.laser_index);
  h5::write<double>(f, L::kPointPhase, ds.phase_deg);
  h5::write<double>(f, L::kPointSolenoid, ds.solenoid);
  h5::write<std::int8_t>(f, L::kPointStatus, ds.status);
  h5::write_strings(f, L::kPointError, ds.error);
  h5::write<std::uint64_t>(f, L::kPointSeed, ds.point_seed);
  h5::write<double>(f, L::kPointWall, ds.wall_s);
  h5::write<double>(f, L::kCrestPhase, ds.crest_phase_deg);
  for (const auto& screen : ds.screens) {
    for (const auto& key : physics::beam_parameter_keys()) {
      h5::write<double>(f, L::output(screen, key), ds.outputs.at(screen).at(key));
      describe(f, L::output(screen, key), L::describe_output(key));
    }
    h5::Handle g = h5::group(f, L::output_group(screen));
    h5::set_attr(g, "z_m", ds.screen_z_m.at(screen));
    h5::set_attr(g, "description",
                 "beam parameters where the particles cross screen '" + screen +
                     "' at z = z_m (attribute, m); NaN where the point did not run or failed");
    g.close();
    h5::write<double>(f, L::reference_energy(screen), ds.reference_energy_MeV.at(screen));
    describe(f, L::reference_energy(screen), {"MeV", "kinetic energy of the reference particle at the screen"});
  }
  for (const char* path :
       {L::kLasers, L::kImages, L::kScreens, L::kGridPhase, L::kGridSolenoid, L::kPointLaserIndex, L::kPointPhase,
        L::kPointSolenoid, L::kPointStatus, L::kPointError, L::kPointSeed, L::kPointWall, L::kCrestPhase})
    describe(f, path, L::describe(path));
  {
    // The status codes by name as well, in the CF conventions' form (flag_values, flag_meanings) that netCDF and
    // xarray readers decode.
    h5::Handle st = h5::open_dataset(f, L::kPointStatus);
    h5::set_attr_uint64s(st, "flag_values", {kNotRun, kDone, kFailed});
    h5::set_attr(st, "flag_meanings", std::string("not_run done failed"));
  }
  f.close(tmp);  // checked: on a full disk this is the call that fails
}

}  // namespace

void write_dataset(const std::string& path, const Dataset& ds) {
  write_atomically(path, [&](const std::string& tmp) { write_contents(tmp, ds); });
}

Dataset read_dataset(const std::string& path) {
  h5::Handle f = h5::open_file(path);
  Dataset ds;
  for (const char* attr : {"photoinj_version", "config", "seed"})
    if (!h5::has_attr(f, attr))
      throw InputError(path + ": missing root attribute '" + std::string(attr) + "' (not a photoinj scan dataset)");
  ds.photoinj_version = h5::get_attr_string(f, "photoinj_version");
  ds.config = h5::get_attr_string(f, "config");
  ds.seed = h5::get_attr_uint64(f, "seed");
  ds.particles = h5::has_attr(f, "particles") ? h5::get_attr_int(f, "particles") : 0;
  ds.min_transmission = h5::has_attr(f, "min_transmission") ? h5::get_attr_double(f, "min_transmission") : 0.2;
  // Files from before the attribute: the window is in the resolved config.
  if (h5::has_attr(f, "energy_window")) {
    ds.energy_window = h5::get_attr_double(f, "energy_window");
  } else {
    try {
      ds.energy_window = toml::parse(ds.config)["energy_window"].value_or(0.0);
    } catch (const toml::parse_error&) {
      ds.energy_window = 0.0;
    }
  }
  ds.shard = h5::has_attr(f, "shard") ? h5::get_attr_string(f, "shard") : "";
  ds.combined_from = h5::has_attr(f, "combined_from") ? h5::get_attr_string(f, "combined_from") : "";

  // Every shape is checked before anything is read, so that a small file declaring huge (never written, chunked)
  // datasets is a named error and not gigabytes of allocation.
  ds.lasers = h5::read_strings(f, L::kLasers);
  const std::vector<hsize_t> dims = h5::shape(f, L::kImages);
  if (dims.size() != 3 || dims[0] != ds.lasers.size() || dims[1] != dims[2])
    throw InputError(path + ": /images must be [L, H, H] with L = the number of /lasers");
  if (dims[1] < 1 || dims[1] > static_cast<hsize_t>(kMaxImageSize))
    throw InputError(path + ": /images are " + std::to_string(dims[1]) + " x " + std::to_string(dims[2]) +
                     " pixels; a scan's images are 1.." + std::to_string(kMaxImageSize) +
                     " pixels wide (the key [image] size_px)");
  const std::vector<hsize_t> nd = h5::shape(f, L::kPointLaserIndex);
  if (nd.size() != 1) throw InputError(path + ": /points/laser_index must be one-dimensional");
  const std::size_t n = static_cast<std::size_t>(nd[0]);
  ds.screens = h5::read_strings(f, L::kScreens);
  {
    const double bytes = static_cast<double>(n) * (96.0 + 104.0 * static_cast<double>(ds.screens.size())) +
                         static_cast<double>(h5::elements(dims)) * 4.0;
    const double memory = static_cast<double>(physical_memory_bytes());
    if (memory > 0 && bytes > 0.5 * memory)
      throw InputError(path + ": " + std::to_string(n) + " points at " + std::to_string(ds.screens.size()) +
                       " screens need about " + format_bytes(bytes) + " of memory, more than half of this machine's " +
                       format_bytes(memory));
  }
  auto need_n = [&](const std::string& what, std::size_t size) {
    if (size != n)
      throw InputError(path + ": " + what + " has " + std::to_string(size) + " entries, expected " + std::to_string(n) +
                       " (one per point)");
  };
  auto read_n = [&](const std::string& what, auto tag) {
    using T = decltype(tag);
    const std::vector<hsize_t> d = h5::shape(f, what);
    need_n(what, d.size() == 1 ? static_cast<std::size_t>(d[0]) : static_cast<std::size_t>(h5::elements(d)));
    return h5::read<T>(f, what);
  };
  std::vector<hsize_t> read_dims;
  ds.images = h5::read<float>(f, L::kImages, &read_dims);
  ds.image_size_px = static_cast<int>(dims[1]);
  {
    h5::Handle img = h5::open_dataset(f, L::kImages);
    ds.image_fov_m = h5::has_attr(img, "fov_m") ? h5::get_attr_double(img, "fov_m") : kNaN;
  }
  if (h5::exists(f, L::kGridPhase)) ds.grid_phase_deg = h5::read<double>(f, L::kGridPhase);
  if (h5::exists(f, L::kGridSolenoid)) ds.grid_solenoid = h5::read<double>(f, L::kGridSolenoid);

  ds.laser_index = h5::read<std::int32_t>(f, L::kPointLaserIndex);
  for (std::size_t i = 0; i < n; ++i)
    if (ds.laser_index[i] < 0 || static_cast<std::size_t>(ds.laser_index[i]) >= ds.lasers.size())
      throw InputError(path + ": /points/laser_index[" + std::to_string(i) +
                       "] = " + std::to_string(ds.laser_index[i]) + " is not an index into /lasers (0.." +
                       std::to_string(static_cast<long long>(ds.lasers.size()) - 1) + ")");
  ds.phase_deg = read_n(L::kPointPhase, double{});
  ds.solenoid = read_n(L::kPointSolenoid, double{});
  ds.status = read_n(L::kPointStatus, std::int8_t{});
  for (std::size_t i = 0; i < n; ++i)
    if (ds.status[i] != kNotRun && ds.status[i] != kDone && ds.status[i] != kFailed)
      throw InputError(path + ": /points/status[" + std::to_string(i) + "] = " + std::to_string(ds.status[i]) +
                       " is not a point status (0 not run, 1 done, 2 failed)");
  if (h5::exists(f, L::kPointError)) {
    need_n(L::kPointError, static_cast<std::size_t>(h5::elements(h5::shape(f, L::kPointError))));
    ds.error = h5::read_strings(f, L::kPointError);
  } else {
    ds.error.assign(n, "");
  }
  ds.point_seed =
      h5::exists(f, L::kPointSeed) ? read_n(L::kPointSeed, std::uint64_t{}) : std::vector<std::uint64_t>(n, 0);
  ds.wall_s = h5::exists(f, L::kPointWall) ? read_n(L::kPointWall, double{}) : std::vector<double>(n, kNaN);
  ds.crest_phase_deg = h5::exists(f, L::kCrestPhase) ? read_n(L::kCrestPhase, double{}) : std::vector<double>(n, kNaN);
  for (const auto& screen : ds.screens) {
    if (screen.empty() || screen.find('/') != std::string::npos || screen == "." || screen == "..")
      throw InputError(path + ": /screens holds '" + screen + "', not a screen name");
    if (ds.outputs.count(screen)) throw InputError(path + ": /screens names '" + screen + "' twice");
    const auto& keys = physics::beam_parameter_keys();
    for (std::size_t k = 0; k < keys.size(); ++k) {
      const std::string p = L::output(screen, keys[k]);
      // The centroid keys came later: a dataset written before them reads them as NaN.
      ds.outputs[screen][keys[k]] = k >= physics::kLegacyBeamParameterCount && !h5::exists(f, p)
                                        ? std::vector<double>(n, kNaN)
                                        : read_n(p, double{});
    }
    h5::Handle g = h5::group(f, L::output_group(screen), false);
    ds.screen_z_m[screen] = h5::has_attr(g, "z_m") ? h5::get_attr_double(g, "z_m") : kNaN;
    const std::string p = L::reference_energy(screen);
    ds.reference_energy_MeV[screen] = h5::exists(f, p) ? read_n(p, double{}) : std::vector<double>(n, kNaN);
  }
  return ds;
}

bool passes_filter(const Dataset& ds, const std::string& screen, std::size_t i) {
  if (ds.status.at(i) != kDone) return false;
  const double n = ds.outputs.at(screen).at("n_particles").at(i);
  return std::isfinite(n) && n >= ds.min_transmission * static_cast<double>(ds.particles);
}

}  // namespace photoinj::scans
