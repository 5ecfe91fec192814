// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/surrogate/dataset.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "photoinj/common/config.hpp"
#include "photoinj/common/dataset_layout.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/h5.hpp"
#include "photoinj/common/output.hpp"

namespace photoinj::surrogate {

namespace L = photoinj::dataset_layout;

namespace {
/// The widest /images photoinj reads (a scan's [image] size_px is at most 4096).
constexpr hsize_t kMaxImageSide = 4096;
}  // namespace

const std::vector<std::string>& default_output_keys() {
  static const std::vector<std::string> keys{"n_particles", "emit_nx_m", "emit_ny_m", "alpha_x",
                                             "alpha_y",     "beta_x_m",  "beta_y_m",  "energy_MeV"};
  static_assert(kDefaultOutputs == 8);
  return keys;
}

const std::vector<std::string>& trainable_output_keys() {
  static const std::vector<std::string> keys{
      "n_particles", "emit_nx_m", "emit_ny_m", "alpha_x",  "alpha_y",  "beta_x_m", "beta_y_m",    "energy_MeV",
      "sigma_x_m",   "sigma_y_m", "sigma_t_s", "charge_C", "mean_x_m", "mean_y_m", "mean_xp_rad", "mean_yp_rad"};
  return keys;
}

std::size_t key_index(const std::vector<std::string>& keys, const std::string& key) {
  return static_cast<std::size_t>(std::find(keys.begin(), keys.end(), key) - keys.begin());
}

void check_output_keys(const std::vector<std::string>& keys, const std::string& what) {
  if (keys.empty()) throw InputError(what + ": no beam parameter");
  const auto& all = trainable_output_keys();
  for (std::size_t k = 0; k < keys.size(); ++k) {
    if (key_index(all, keys[k]) == all.size()) {
      std::string list;
      for (const auto& a : all) list += (list.empty() ? "" : ", ") + a;
      throw InputError(what + ": '" + keys[k] + "' is not a beam parameter (" + list + ")");
    }
    if (key_index(keys, keys[k]) != k) throw InputError(what + ": '" + keys[k] + "' twice");
  }
}

const std::array<std::string, 2>& scalar_keys() {
  static const std::array<std::string, 2> keys{"phase_deg", "solenoid"};
  return keys;
}

namespace {

std::vector<std::string> group_members(hid_t loc, const std::string& path) {
  h5::Handle g = h5::group(loc, path, false);
  H5G_info_t info;
  h5::check_read(H5Gget_info(g, &info), "H5Gget_info", h5::name_of(g));
  std::vector<std::string> names;
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    ssize_t len = H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
    if (len < 0) continue;
    std::string name(static_cast<std::size_t>(len) + 1, '\0');
    H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), name.size(), H5P_DEFAULT);
    name.resize(static_cast<std::size_t>(len));
    names.push_back(name);
  }
  return names;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s.empty() ? "none" : s;
}

}  // namespace

Dataset Dataset::read(const std::string& path, const std::string& screen, const std::vector<std::string>& keys) {
  check_output_keys(keys, path + ": the outputs to read");
  Dataset d;
  d.path = path;
  d.screen = screen;
  d.output_keys = keys;
  h5::Handle f = h5::open_file(path);
  auto need = [&](const std::string& obj) {
    if (!h5::exists(f, obj)) throw InputError(path + ": missing '" + obj + "' (not a photoinj scan dataset?)");
  };
  for (const char* obj :
       {L::kLasers, L::kImages, L::kPointLaserIndex, L::kPointPhase, L::kPointSolenoid, L::kPointStatus, L::kOutputs})
    need(obj);
  d.screens = group_members(f, L::kOutputs);
  if (!screen.empty() && std::find(d.screens.begin(), d.screens.end(), screen) == d.screens.end())
    throw InputError(path + ": no screen '" + screen + "' in /outputs (the dataset has: " + join(d.screens) + ")");

  d.lasers = h5::read_strings(f, L::kLasers);
  // Shapes first: a small file may declare huge datasets; nothing is allocated for one beyond the limits.
  std::vector<hsize_t> dims = h5::shape(f, L::kImages);
  if (dims.size() != 3 || dims[0] != d.lasers.size() || dims[1] == 0 || dims[2] == 0)
    throw InputError(path + ": /images must be [L, H, W] with L = " + std::to_string(d.lasers.size()) +
                     " lasers and H, W > 0");
  if (dims[1] > kMaxImageSide || dims[2] > kMaxImageSide)
    throw InputError(path + ": /images are " + std::to_string(dims[1]) + " x " + std::to_string(dims[2]) +
                     " pixels, more than the " + std::to_string(kMaxImageSide) +
                     " a scan makes (the key [image] size_px)");
  {
    const std::vector<hsize_t> nd = h5::shape(f, L::kPointStatus);
    const double n = static_cast<double>(h5::elements(nd));
    const double bytes = n * (8.0 * double(keys.size() + 1) + 64.0) + static_cast<double>(h5::elements(dims)) * 4.0;
    const double memory = static_cast<double>(physical_memory_bytes());
    if (memory > 0 && bytes > 0.5 * memory)
      throw InputError(path + ": its " + std::to_string(static_cast<long long>(n)) + " points need about " +
                       format_bytes(bytes) + " of memory, more than half of this machine's " + format_bytes(memory));
    for (const char* obj : {L::kPointLaserIndex, L::kPointPhase, L::kPointSolenoid})
      if (h5::elements(h5::shape(f, obj)) != h5::elements(nd))
        throw InputError(path + ": " + obj + " has " + std::to_string(h5::elements(h5::shape(f, obj))) +
                         " entries, /points/status " + std::to_string(h5::elements(nd)));
  }
  d.images = h5::read<float>(f, L::kImages, &dims);
  d.height = static_cast<int>(dims[1]);
  d.width = static_cast<int>(dims[2]);
  for (float v : d.images)
    if (!std::isfinite(v)) throw InputError(path + ": /images holds a non-finite pixel");

  d.laser_index = h5::read<std::int32_t>(f, L::kPointLaserIndex);
  d.phase_deg = h5::read<double>(f, L::kPointPhase);
  d.solenoid = h5::read<double>(f, L::kPointSolenoid);
  d.status = h5::read<std::int8_t>(f, L::kPointStatus);
  const std::size_t n = d.status.size();
  auto same_length = [&](std::size_t m, const std::string& obj) {
    if (m != n)
      throw InputError(path + ": " + obj + " has " + std::to_string(m) + " entries, /points/status " +
                       std::to_string(n));
  };
  same_length(d.laser_index.size(), L::kPointLaserIndex);
  same_length(d.phase_deg.size(), L::kPointPhase);
  same_length(d.solenoid.size(), L::kPointSolenoid);
  for (std::size_t i = 0; i < n; ++i)
    if (d.status[i] < 0 || d.status[i] > 2)
      throw InputError(path + ": /points/status[" + std::to_string(i) + "] = " + std::to_string(d.status[i]) +
                       " is not a point status (0 not run, 1 done, 2 failed)");
  for (std::size_t i = 0; i < n; ++i)
    if (d.laser_index[i] < 0 || static_cast<std::size_t>(d.laser_index[i]) >= d.lasers.size())
      throw InputError(path + ": /points/laser_index[" + std::to_string(i) + "] = " + std::to_string(d.laser_index[i]) +
                       " is not a laser index (0.." + std::to_string(d.lasers.size()) + ")");

  d.outputs.assign(n, std::vector<double>(keys.size(), std::nan("")));
  d.n_particles.assign(n, std::nan(""));
  auto read_output = [&](const std::string& key) {
    const std::string obj = L::output(screen, key);
    need(obj);
    std::vector<double> v = h5::read<double>(f, obj);
    same_length(v.size(), obj);
    return v;
  };
  if (!screen.empty()) {
    d.n_particles = read_output("n_particles");
    for (std::size_t k = 0; k < keys.size(); ++k) {
      const std::vector<double> v = keys[k] == "n_particles" ? d.n_particles : read_output(keys[k]);
      for (std::size_t i = 0; i < n; ++i) d.outputs[i][k] = v[i];
    }
  }

  if (h5::has_attr(f, "photoinj_version")) d.photoinj_version = h5::get_attr_string(f, "photoinj_version");
  if (h5::has_attr(f, "config")) {
    d.config_text = h5::get_attr_string(f, "config");
    // The scan's config is the scans subsystem's schema: read only the keys the surrogate needs, tolerate others.
    toml::table t = parse_toml_string(d.config_text, path + ":/@config");
    if (auto p = t["particles"].value<std::int64_t>()) d.particles = *p;
    if (auto s = t["image"]["size_px"].value<std::int64_t>()) d.size_px = static_cast<int>(*s);
    if (auto fv = t["image"]["fov_m"].value<double>()) d.fov_m = *fv;
    if (auto w = t["energy_window"].value<double>()) d.energy_window = *w;
  }
  // The attributes of docs/dataset.md take precedence over the config text.
  if (h5::has_attr(f, "particles")) d.particles = h5::get_attr_int(f, "particles");
  if (h5::has_attr(f, "min_transmission")) d.min_transmission = h5::get_attr_double(f, "min_transmission");
  {
    h5::Handle img = h5::open_dataset(f, L::kImages);
    if (h5::has_attr(img, "fov_m")) d.fov_m = h5::get_attr_double(img, "fov_m");
    if (h5::has_attr(img, "size_px")) d.size_px = static_cast<int>(h5::get_attr_int(img, "size_px"));
  }
  return d;
}

std::string FilterResult::summary() const {
  std::ostringstream os;
  os << kept.size() << " points pass (status 1, finite outputs, n_particles >= " << min_particles << " of "
     << particles_ref << " from the " << particles_source << "); dropped: " << not_done << " not run, " << failed
     << " failed, " << non_finite << " non-finite, " << below << " below the transmission threshold";
  return os.str();
}

FilterResult filter_points(const Dataset& data, double transmission_min, std::int64_t particles_override) {
  FilterResult r;
  if (transmission_min < 0.0) transmission_min = std::isfinite(data.min_transmission) ? data.min_transmission : 0.2;
  r.transmission_min = transmission_min;
  if (!(transmission_min >= 0.0 && transmission_min <= 1.0))
    throw InputError("transmission_min = " + std::to_string(transmission_min) + ": must be in [0, 1]");
  if (particles_override > 0) {
    r.particles_ref = static_cast<double>(particles_override);
    r.particles_source = "train config";
  } else if (data.particles > 0) {
    r.particles_ref = static_cast<double>(data.particles);
    r.particles_source = "dataset";
  } else {
    // No count recorded: the largest transmitted count of any done point is the best lower bound of the emitted one.
    for (std::size_t i = 0; i < data.n_points(); ++i)
      if (data.status[i] == 1 && std::isfinite(data.n_particles[i]))
        r.particles_ref = std::max(r.particles_ref, data.n_particles[i]);
    r.particles_source = "max n_particles of the done points";
  }
  r.min_particles = transmission_min * r.particles_ref;
  for (std::size_t i = 0; i < data.n_points(); ++i) {
    if (data.status[i] == 0) {
      ++r.not_done;
      continue;
    }
    if (data.status[i] != 1) {
      ++r.failed;
      continue;
    }
    // The transmission test comes first: a setting that transmits no particle has n_particles = 0 and, by design,
    // NaN moments (physics/diagnostics.hpp); it is dropped for its transmission, not for its NaNs.
    if (std::isfinite(data.n_particles[i]) && data.n_particles[i] < r.min_particles) {
      ++r.below;
      continue;
    }
    bool finite = true;
    for (double v : data.outputs[i]) finite = finite && std::isfinite(v);
    if (!finite) {
      ++r.non_finite;
      continue;
    }
    r.kept.push_back(i);
  }
  return r;
}

namespace {
/// Intensity-weighted central second moments of an image (px^2, x over columns, y over rows) and its total
/// intensity; negative pixel values (camera noise below the pedestal) count as 0. Coordinates from the image
/// centre, so that <x^2> - <x>^2 cancels little for a centred spot.
struct ImageMoments {
  double total = 0, var_x = 0, var_y = 0, mean_x = 0, mean_y = 0;
};
ImageMoments image_moments(const float* image, int height, int width) {
  const double xc = 0.5 * (width - 1), yc = 0.5 * (height - 1);
  double s = 0, sx = 0, sxx = 0, sy = 0, syy = 0;
  for (int r = 0; r < height; ++r) {
    const double y = r - yc;
    for (int c = 0; c < width; ++c) {
      const float p = image[static_cast<std::size_t>(r) * width + c];
      const double v = p < 0 ? 0.0 : double(p), x = c - xc;  // a NaN stays NaN (and is refused)
      s += v;
      sx += v * x;
      sxx += v * x * x;
      sy += v * y;
      syy += v * y * y;
    }
  }
  if (!(s > 0) || !std::isfinite(s)) return {s, 0, 0};
  const double mx = sx / s, my = sy / s;
  return {s, std::max(0.0, sxx / s - mx * mx), std::max(0.0, syy / s - my * my), mx, my};
}
}  // namespace

std::array<double, 2> image_centroid_px(const float* image, int height, int width) {
  const ImageMoments m = image_moments(image, height, width);
  if (!(m.total > 0) || !std::isfinite(m.total))
    throw InputError("image_centroid_px: the image's total intensity is " + std::to_string(m.total) +
                     ": no centroid to compute (an empty or corrupt image)");
  return {m.mean_x, m.mean_y};
}

double image_rms_px(const float* image, int height, int width) {
  const ImageMoments m = image_moments(image, height, width);
  return m.total > 0 ? std::sqrt(m.var_x + m.var_y) : 0.0;
}

std::array<double, 2> image_rms_widths_px(const float* image, int height, int width) {
  const ImageMoments m = image_moments(image, height, width);
  if (!(m.total > 0) || !std::isfinite(m.total))
    throw InputError("image_rms_widths_px: the image's total intensity is " + std::to_string(m.total) +
                     ": no width to compute (an empty or corrupt image)");
  return {std::sqrt(m.var_x), std::sqrt(m.var_y)};
}

std::vector<float> quarter_turn(const float* image, int height, int width) {
  if (height != width || height <= 0)
    throw InputError("quarter_turn: a " + std::to_string(height) + "x" + std::to_string(width) +
                     " image is not square: a quarter turn does not map its pixel grid onto itself");
  const std::size_t n = static_cast<std::size_t>(width);
  std::vector<float> out(n * n);
  for (std::size_t r = 0; r < n; ++r)
    for (std::size_t c = 0; c < n; ++c) out[r * n + c] = image[c * n + (n - 1 - r)];
  return out;
}

std::vector<TurnedOutput> quarter_turn_outputs(const std::vector<std::string>& keys) {
  // (x, y) -> (-y, x): a key of one plane takes its partner's value in the other, with the sign of the turn for the
  // centroid (first moments) and + for second moments; the rest are invariant.
  struct Partner {
    const char* key;
    const char* from;
    double sign;
  };
  static const Partner table[] = {
      {"emit_nx_m", "emit_ny_m", 1}, {"emit_ny_m", "emit_nx_m", 1},      {"alpha_x", "alpha_y", 1},
      {"alpha_y", "alpha_x", 1},     {"beta_x_m", "beta_y_m", 1},        {"beta_y_m", "beta_x_m", 1},
      {"sigma_x_m", "sigma_y_m", 1}, {"sigma_y_m", "sigma_x_m", 1},      {"mean_x_m", "mean_y_m", -1},
      {"mean_y_m", "mean_x_m", 1},   {"mean_xp_rad", "mean_yp_rad", -1}, {"mean_yp_rad", "mean_xp_rad", 1},
  };
  std::vector<TurnedOutput> map;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    TurnedOutput t{k, 1.0};
    for (const Partner& p : table)
      if (keys[k] == p.key) {
        t = {key_index(keys, p.from), p.sign};
        if (t.from == keys.size())
          throw InputError("a quarter turn maps " + keys[k] + " from " + p.from +
                           ", which is not among the model's outputs (add it, or turn quarter turns off)");
      }
    map.push_back(t);
  }
  return map;
}

std::string laser_kind(const std::string& spec) { return spec.substr(0, spec.find(':')); }

}  // namespace photoinj::surrogate
