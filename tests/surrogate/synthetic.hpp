#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Synthetic scan datasets for the surrogate's tests, written in exactly the layout of docs/formats.md
// ("Dataset file") and docs/dataset.md, so that the trainer is developed and tested before real scans exist.
//
// The images are top-hat discs and truncated Gaussians rendered on the scan's grid (row 0 at +y, pixel-averaged
// by 4x4 sub-sampling, normalized to max 1). The beam parameters are known smooth functions of the image's rms
// sizes (sx, sy, measured on the image itself: "image moments") and of the settings (phase, solenoid), shaped
// like the paper's data: a transmission window in phase (points outside it fall below the 20% filter), emittances
// with a minimum in solenoid strength that moves with the spot size, Twiss functions varying by orders of
// magnitude less than the paper's so that a short training can reach them, and an energy set by the phase.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "photoinj/common/h5.hpp"

namespace photoinj::testing {

struct SyntheticLaser {
  bool gaussian = false;
  double r_m = 0.6e-3;        ///< tophat radius
  double sx_m = 0, sy_m = 0;  ///< gaussian rms widths (cut at 3 sigma)
  double cx_m = 0, cy_m = 0;  ///< the spot's centre on the cathode (offset from the axis)
  std::string spec() const {
    char buf[160];
    if (gaussian)
      std::snprintf(buf, sizeof buf, "gaussian:sx=%gmm,sy=%gmm", sx_m * 1e3, sy_m * 1e3);
    else
      std::snprintf(buf, sizeof buf, "tophat:r=%gmm", r_m * 1e3);
    std::string s = buf;
    if (cx_m != 0 || cy_m != 0) {
      std::snprintf(buf, sizeof buf, ",cx=%gmm,cy=%gmm", cx_m * 1e3, cy_m * 1e3);
      s += buf;
    }
    return s;
  }
};

struct SyntheticSpec {
  int size_px = 16;
  double fov_m = 4e-3;
  std::int64_t particles = 5000;
  std::vector<SyntheticLaser> lasers;
  std::vector<double> phases_deg, solenoids;
  std::vector<std::string> screens{"gun_exit"};
  bool write_config = true;          ///< the root `config` attribute (TOML)
  bool write_particles_attr = true;  ///< the root `particles` attribute of docs/dataset.md
  int failed_every = 0;              ///< mark every n-th point failed (status 2, NaN outputs); 0: none
  bool write_centroid = false;       ///< also the centroid keys (synthetic_centroid)
};

/// The rendered image of a laser: size x size floats, row-major, row 0 at +y.
inline std::vector<float> render_synthetic(const SyntheticLaser& l, int size, double fov_m) {
  std::vector<float> img(static_cast<std::size_t>(size) * size, 0.0f);
  const double px = fov_m / size;
  const int sub = 4;
  float peak = 0;
  for (int row = 0; row < size; ++row)
    for (int col = 0; col < size; ++col) {
      double acc = 0;
      for (int a = 0; a < sub; ++a)
        for (int b = 0; b < sub; ++b) {
          const double x = -fov_m / 2 + (col + (b + 0.5) / sub) * px - l.cx_m;
          const double y = fov_m / 2 - (row + (a + 0.5) / sub) * px - l.cy_m;
          if (l.gaussian) {
            const double u = x / l.sx_m, v = y / l.sy_m;
            if (u * u + v * v <= 9.0) acc += std::exp(-0.5 * (u * u + v * v));
          } else if (x * x + y * y <= l.r_m * l.r_m) {
            acc += 1.0;
          }
        }
      img[static_cast<std::size_t>(row) * size + col] = static_cast<float>(acc / (sub * sub));
      peak = std::max(peak, img[static_cast<std::size_t>(row) * size + col]);
    }
  for (float& v : img) v /= peak;
  return img;
}

/// rms sizes (x, y) of an image in metres, about its centroid.
inline std::array<double, 2> image_rms_m(const std::vector<float>& img, int size, double fov_m) {
  const double px = fov_m / size;
  double s = 0, sx = 0, sy = 0, sxx = 0, syy = 0;
  for (int row = 0; row < size; ++row)
    for (int col = 0; col < size; ++col) {
      const double v = img[static_cast<std::size_t>(row) * size + col];
      const double x = (col + 0.5) * px, y = (row + 0.5) * px;
      s += v;
      sx += v * x;
      sy += v * y;
      sxx += v * x * x;
      syy += v * y * y;
    }
  const double mx = sx / s, my = sy / s;
  return {std::sqrt(sxx / s - mx * mx), std::sqrt(syy / s - my * my)};
}

/// The synthetic beam parameters (docs/formats.md order) of an image of rms sizes (sx, sy) at a setting.
/// `screen_index` shifts them so that two screens differ.
inline std::array<double, 8> synthetic_outputs(double sx_m, double sy_m, double phase_deg, double solenoid,
                                               std::int64_t particles, int screen_index = 0) {
  const double ax = sx_m / 1e-3, ay = sy_m / 1e-3;  // rms sizes in mm
  const double ph = phase_deg * 3.14159265358979323846 / 180.0;
  const double transmission = std::exp(-std::pow((phase_deg - 10.0) / 45.0, 2)) * (1.0 - 0.1 * (ax + ay) / 2);
  const double k = 1.0 + 0.5 * screen_index;
  std::array<double, 8> o;
  o[0] = std::floor(double(particles) * transmission);
  o[1] = k * 1e-6 * (1 + 2 * ax) * (1 + 3 * std::pow(solenoid - 0.8 - 0.3 * ax, 2)) * (1 + 0.2 * std::sin(ph));
  o[2] = k * 1e-6 * (1 + 2 * ay) * (1 + 3 * std::pow(solenoid - 0.8 - 0.3 * ay, 2)) * (1 + 0.2 * std::sin(ph));
  o[3] = k * (-20 * (solenoid - 0.7) * (1 + ax) + 5 * std::cos(ph));
  o[4] = k * (-20 * (solenoid - 0.7) * (1 + ay) + 5 * std::cos(ph));
  o[5] = k * (2 + 30 * std::pow(solenoid - 0.6, 2) * (1 + ax) + 3 * std::sin(ph));
  o[6] = k * (2 + 30 * std::pow(solenoid - 0.6, 2) * (1 + ay) + 3 * std::sin(ph));
  o[7] = 10 * screen_index + 4.0 + 0.3 * std::cos(ph) - 0.05 * (ax + ay);
  return o;
}

/// The synthetic centroid at the screen (mean_x_m, mean_y_m, mean_xp_rad, mean_yp_rad) of a spot centred at
/// (cx, cy) on the cathode: a linear transfer that scales with the solenoid (focusing) and turns the offset by
/// the solenoid's Larmor angle, as a solenoid's single-particle map does; zero for a centred spot.
inline std::array<double, 4> synthetic_centroid(double cx_m, double cy_m, double phase_deg, double solenoid) {
  const double theta = 0.8 * solenoid, m = 1.6 - 0.9 * solenoid + 0.002 * phase_deg, mp = -2.0 * solenoid;
  const double u = cx_m * std::cos(theta) - cy_m * std::sin(theta), v = cx_m * std::sin(theta) + cy_m * std::cos(theta);
  return {m * u, m * v, mp * u, mp * v};
}

/// Writes the dataset file.
inline void write_synthetic(const std::string& path, const SyntheticSpec& s) {
  namespace h5 = photoinj::h5;
  const std::size_t L = s.lasers.size(), P = s.phases_deg.size(), Q = s.solenoids.size(), N = L * P * Q;
  h5::Handle f = h5::create_file(path);
  h5::set_attr(f, "photoinj_version", std::string("0.1.0+synthetic"));
  h5::set_attr(f, "seed", std::int64_t{1});
  if (s.write_particles_attr) h5::set_attr(f, "particles", s.particles);
  if (s.write_config) {
    std::string cfg = "beamline = \"drift\"\nparticles = " + std::to_string(s.particles) +
                      "\nseed = 1\n[image]\nsize_px = " + std::to_string(s.size_px) +
                      "\nfov_m = " + std::to_string(s.fov_m) + "\n";
    h5::set_attr(f, "config", cfg);
  }
  std::vector<std::string> specs;
  std::vector<float> images;
  std::vector<std::array<double, 2>> rms;
  std::vector<std::array<double, 2>> centre;
  for (const auto& l : s.lasers) {
    centre.push_back({l.cx_m, l.cy_m});
    specs.push_back(l.spec());
    auto img = render_synthetic(l, s.size_px, s.fov_m);
    rms.push_back(image_rms_m(img, s.size_px, s.fov_m));
    images.insert(images.end(), img.begin(), img.end());
  }
  h5::write_strings(f, "/lasers", specs);
  h5::write(f, "/images", images.data(),
            {static_cast<hsize_t>(L), static_cast<hsize_t>(s.size_px), static_cast<hsize_t>(s.size_px)});
  std::vector<std::int32_t> li(N);
  std::vector<double> ph(N), so(N);
  std::vector<std::int8_t> st(N, 1);
  for (std::size_t i = 0; i < N; ++i) {
    li[i] = static_cast<std::int32_t>(i / (P * Q));
    ph[i] = s.phases_deg[(i / Q) % P];
    so[i] = s.solenoids[i % Q];
    if (s.failed_every > 0 && i % static_cast<std::size_t>(s.failed_every) == 0) st[i] = 2;
  }
  h5::write(f, "/points/laser_index", li);
  h5::write(f, "/points/phase_deg", ph);
  h5::write(f, "/points/solenoid", so);
  h5::write(f, "/points/status", st);
  const char* keys[8] = {"n_particles", "emit_nx_m", "emit_ny_m", "alpha_x",
                         "alpha_y",     "beta_x_m",  "beta_y_m",  "energy_MeV"};
  for (std::size_t sc = 0; sc < s.screens.size(); ++sc) {
    std::vector<std::vector<double>> cols(8, std::vector<double>(N));
    for (std::size_t i = 0; i < N; ++i) {
      const auto o = synthetic_outputs(rms[li[i]][0], rms[li[i]][1], ph[i], so[i], s.particles, int(sc));
      for (int k = 0; k < 8; ++k) cols[k][i] = st[i] == 1 ? o[k] : std::nan("");
    }
    for (int k = 0; k < 8; ++k) h5::write(f, "/outputs/" + s.screens[sc] + "/" + keys[k], cols[k]);
    if (!s.write_centroid) continue;
    const char* centroid_keys[4] = {"mean_x_m", "mean_y_m", "mean_xp_rad", "mean_yp_rad"};
    std::vector<std::vector<double>> c(4, std::vector<double>(N));
    for (std::size_t i = 0; i < N; ++i) {
      const auto o = synthetic_centroid(centre[li[i]][0], centre[li[i]][1], ph[i], so[i]);
      for (int k = 0; k < 4; ++k) c[k][i] = st[i] == 1 ? o[k] : std::nan("");
    }
    for (int k = 0; k < 4; ++k) h5::write(f, "/outputs/" + s.screens[sc] + "/" + centroid_keys[k], c[k]);
  }
}

/// A small grid: `n_tophat` top-hats (0.4 mm up, step 0.15 mm) and `n_gauss` Gaussians.
inline SyntheticSpec small_spec(int n_tophat, int n_gauss, std::vector<double> phases, std::vector<double> solenoids,
                                int size_px = 16) {
  SyntheticSpec s;
  s.size_px = size_px;
  for (int i = 0; i < n_tophat; ++i) s.lasers.push_back({false, (0.4 + 0.15 * i) * 1e-3});
  const double gx[] = {0.3, 0.45, 0.6, 0.35, 0.5, 0.4}, gy[] = {0.45, 0.3, 0.6, 0.55, 0.35, 0.4};
  for (int i = 0; i < n_gauss; ++i) s.lasers.push_back({true, 0, gx[i % 6] * 1e-3, gy[i % 6] * 1e-3});
  s.phases_deg = std::move(phases);
  s.solenoids = std::move(solenoids);
  return s;
}

inline std::vector<double> range_inclusive(double start, double stop, double step) {
  std::vector<double> v;
  for (int k = 0; start + k * step <= stop + 1e-9 * step; ++k) v.push_back(start + k * step);
  return v;
}

}  // namespace photoinj::testing
