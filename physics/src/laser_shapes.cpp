// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/physics/laser_shapes.hpp"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/physics/quasirandom.hpp"

namespace photoinj::physics {

namespace {

using constants::pi;

/// The largest raster side (pixels): 2048^2 doubles, 32 MB.
constexpr int kMaxSide = 2048;

std::string fmt(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

/// Uniform in [0, 1) from 53 random bits: the same sequence on every platform.
double uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

/// A standard normal by Box-Muller from two uniforms (deterministic, unlike std::normal_distribution).
double normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - uniform(rng), u2 = uniform(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * pi * u2);
}

struct Bounds {
  double lo, hi;
  bool integer = false;
};

double number_in(const std::map<std::string, std::string>& o, const std::string& key, Bounds b, double fallback,
                 const std::string& spec) {
  auto it = o.find(key);
  if (it == o.end()) return fallback;
  const double v = parse_finite(it->second, "laser spec '" + spec + "': " + key);
  if (v < b.lo || v > b.hi || (b.integer && v != std::floor(v)))
    throw InputError("laser spec '" + spec + "': " + key + " = " + it->second + " is outside [" + fmt(b.lo) + ", " +
                     fmt(b.hi) + "]" + (b.integer ? " (an integer)" : ""));
  return v;
}

double length_in(const std::map<std::string, std::string>& o, const std::string& key, double lo_m, double hi_m,
                 double fallback, const std::string& spec) {
  auto it = o.find(key);
  if (it == o.end()) return fallback;
  const std::string ctx = "laser spec '" + spec + "': " + key;
  const double v = parse_length_with_unit_m(it->second, ctx);
  if (v < lo_m || v > hi_m)
    throw InputError(ctx + " = " + it->second + " is outside [" + fmt(lo_m * 1e6) + "um, " + fmt(hi_m * 1e6) + "um]");
  return v;
}

}  // namespace

const std::vector<std::string>& shaped_keys() {
  static const std::vector<std::string> k{"r",           "order",      "ellipticity",  "angle",       "dx",
                                          "dy",          "hotspots",   "hotspot_size", "hotspot_amp", "rings",
                                          "ring_period", "speckle",    "grain",        "gradient",    "gradient_angle",
                                          "halo",        "halo_width", "clip",         "seed",        "pixel"};
  return k;
}

ShapedLaser parse_shaped(const std::map<std::string, std::string>& o, const std::string& spec) {
  ShapedLaser s;
  if (!o.count("r")) throw InputError("laser spec '" + spec + "': shaped needs r=<half-intensity radius>");
  s.radius_m = length_in(o, "r", 1e-6, 0.05, s.radius_m, spec);
  s.order = number_in(o, "order", {1.0, 100.0}, s.order, spec);
  s.ellipticity = number_in(o, "ellipticity", {0.2, 5.0}, s.ellipticity, spec);
  s.angle_rad = deg_to_rad(number_in(o, "angle", {-360.0, 360.0}, 0.0, spec));
  s.dx_m = length_in(o, "dx", -0.05, 0.05, 0.0, spec);
  s.dy_m = length_in(o, "dy", -0.05, 0.05, 0.0, spec);
  s.hotspots = static_cast<int>(number_in(o, "hotspots", {0.0, 50.0, true}, 0.0, spec));
  s.hotspot_size_m = length_in(o, "hotspot_size", 1e-6, 0.05, s.hotspot_size_m, spec);
  s.hotspot_amp = number_in(o, "hotspot_amp", {0.0, 10.0}, s.hotspot_amp, spec);
  s.rings = number_in(o, "rings", {0.0, 0.99}, 0.0, spec);
  s.ring_period_m = length_in(o, "ring_period", 1e-6, 0.05, s.ring_period_m, spec);
  s.speckle = number_in(o, "speckle", {0.0, 1.0}, 0.0, spec);
  s.grain_m = length_in(o, "grain", 1e-7, 0.01, s.grain_m, spec);
  s.gradient = number_in(o, "gradient", {0.0, 1.0}, 0.0, spec);
  s.gradient_angle_rad = deg_to_rad(number_in(o, "gradient_angle", {-360.0, 360.0}, 0.0, spec));
  s.halo = number_in(o, "halo", {0.0, 1.0}, 0.0, spec);
  s.halo_width_m = length_in(o, "halo_width", 1e-6, 0.05, s.halo_width_m, spec);
  s.clip_m = o.count("clip") ? length_in(o, "clip", 1e-6, 0.05, 0.0, spec) : 0.0;
  if (auto it = o.find("seed"); it != o.end()) {
    char* end = nullptr;
    errno = 0;
    const unsigned long long v = std::strtoull(it->second.c_str(), &end, 10);
    if (it->second.empty() || *end != '\0' || errno == ERANGE || it->second[0] == '-')
      throw InputError("laser spec '" + spec + "': seed = " + it->second + " is not an integer in 0..2^64-1");
    s.seed = v;
  }
  s.pixel_m = length_in(o, "pixel", 1e-6, 1e-3, s.pixel_m, spec);
  return s;
}

std::string ShapedLaser::spec() const {
  const ShapedLaser d;
  std::string t = "shaped:r=" + fmt(radius_m * 1e6) + "um";
  auto num = [&](const char* k, double v, double dv) {
    if (v != dv) t += std::string(",") + k + "=" + fmt(v);
  };
  auto len = [&](const char* k, double v, double dv) {
    if (v != dv) t += std::string(",") + k + "=" + fmt(v * 1e6) + "um";
  };
  num("order", order, d.order);
  num("ellipticity", ellipticity, d.ellipticity);
  num("angle", rad_to_deg(angle_rad), 0.0);
  len("dx", dx_m, 0.0);
  len("dy", dy_m, 0.0);
  if (hotspots > 0) {
    t += ",hotspots=" + std::to_string(hotspots);
    len("hotspot_size", hotspot_size_m, d.hotspot_size_m);
    num("hotspot_amp", hotspot_amp, d.hotspot_amp);
  }
  if (rings > 0) {
    num("rings", rings, 0.0);
    len("ring_period", ring_period_m, d.ring_period_m);
  }
  if (speckle > 0) {
    num("speckle", speckle, 0.0);
    len("grain", grain_m, d.grain_m);
  }
  if (gradient > 0) {
    num("gradient", gradient, 0.0);
    num("gradient_angle", rad_to_deg(gradient_angle_rad), 0.0);
  }
  if (halo > 0) {
    num("halo", halo, 0.0);
    len("halo_width", halo_width_m, d.halo_width_m);
  }
  len("clip", clip_m, 0.0);
  if (hotspots > 0 || speckle > 0) t += ",seed=" + std::to_string(seed);
  len("pixel", pixel_m, d.pixel_m);
  return t;
}

std::vector<double> rasterize(const ShapedLaser& s, int& width, int& height) {
  const double r = s.radius_m, a = r * std::sqrt(s.ellipticity), b = r / std::sqrt(s.ellipticity);
  const double d = std::hypot(s.dx_m, s.dy_m);
  // Where the flat top has fallen to 6e-6 of its peak: ln 2 rho^(2n) = 12.
  const double rho_max = std::pow(12.0 / std::log(2.0), 1.0 / (2.0 * s.order));
  double extent = d + std::max(a, b) * rho_max;
  if (s.hotspots > 0) extent = std::max(extent, d + std::max(a, b) + 4.0 * s.hotspot_size_m);
  if (s.halo > 0) extent = std::max(extent, d + 4.5 * s.halo_width_m);
  if (s.clip_m > 0) extent = std::min(extent, s.clip_m);
  const double p = s.pixel_m;
  const int half = static_cast<int>(std::ceil(extent / p)) + 2;
  if (2 * half > kMaxSide)
    throw InputError("laser spec '" + s.spec() + "': the spot needs " + std::to_string(2 * half) +
                     " pixels a side at pixel = " + fmt(p * 1e6) + "um (at most " + std::to_string(kMaxSide) +
                     "; give a larger pixel=)");
  width = height = 2 * half;
  const std::size_t n = static_cast<std::size_t>(width) * height;
  const double ca = std::cos(s.angle_rad), sa = std::sin(s.angle_rad);
  const double cg = std::cos(s.gradient_angle_rad), sg = std::sin(s.gradient_angle_rad);

  // The random structure, from the spot's seed: hot spots' places (uniform over the spot's area inside rho 0.8),
  // then the speckle's white noise.
  std::mt19937_64 rng(splitmix64(s.seed));
  std::vector<std::array<double, 2>> spots;
  for (int k = 0; k < s.hotspots; ++k) {
    const double rho = 0.8 * std::sqrt(uniform(rng)), phi = 2.0 * pi * uniform(rng);
    const double xp = a * rho * std::cos(phi), yp = b * rho * std::sin(phi);
    spots.push_back({s.dx_m + ca * xp - sa * yp, s.dy_m + sa * xp + ca * yp});
  }
  std::vector<double> z;
  if (s.speckle > 0) {
    // A Gaussian random field of correlation length `grain`: white noise convolved with a Gaussian kernel (rms
    // grain), separably, then scaled to unit rms over the raster (so that `speckle` is its contrast).
    z.resize(n);
    for (double& v : z) v = normal(rng);
    const double sig = s.grain_m / p;
    const int kr = std::max(1, static_cast<int>(std::ceil(3.0 * sig)));
    std::vector<double> kern(2 * kr + 1);
    for (int i = -kr; i <= kr; ++i) kern[i + kr] = std::exp(-0.5 * i * i / std::max(sig * sig, 1e-12));
    // Each output sums its taps in ascending offset, skipping taps outside the raster; both passes run a tap over a
    // whole row at a time (the same sums in the same order, vectorized across the outputs).
    std::vector<double> tmp(n, 0.0);
    for (int row = 0; row < height; ++row) {
      const double* zr = z.data() + static_cast<std::size_t>(row) * width;
      double* tr = tmp.data() + static_cast<std::size_t>(row) * width;
      for (int i = -kr; i <= kr; ++i) {
        const double k = kern[i + kr];
        const int c0 = std::max(0, -i), c1 = std::min(width, width - i);
        for (int c = c0; c < c1; ++c) tr[c] += k * zr[c + i];
      }
    }
    std::fill(z.begin(), z.end(), 0.0);
    for (int row = 0; row < height; ++row) {
      double* zr = z.data() + static_cast<std::size_t>(row) * width;
      for (int i = -kr; i <= kr; ++i) {
        const int rr = row + i;
        if (rr < 0 || rr >= height) continue;
        const double k = kern[i + kr];
        const double* tr = tmp.data() + static_cast<std::size_t>(rr) * width;
        for (int c = 0; c < width; ++c) zr[c] += k * tr[c];
      }
    }
    double ss = 0.0;
    for (double v : z) ss += v * v;
    const double rms = std::sqrt(ss / static_cast<double>(n));
    if (rms > 0)
      for (double& v : z) v /= rms;
  }

  std::vector<double> img(n, 0.0);
  for (int row = 0; row < height; ++row) {
    const double y = (0.5 * height - row - 0.5) * p;
    for (int c = 0; c < width; ++c) {
      const double x = (c + 0.5 - 0.5 * width) * p;
      const std::size_t i = static_cast<std::size_t>(row) * width + c;
      if (s.clip_m > 0 && x * x + y * y > s.clip_m * s.clip_m) continue;
      const double xr = x - s.dx_m, yr = y - s.dy_m;
      const double xp = ca * xr + sa * yr, yp = -sa * xr + ca * yr;  // the spot's own axes
      const double rho = std::sqrt((xp / a) * (xp / a) + (yp / b) * (yp / b));
      double v = std::exp(-std::log(2.0) * std::pow(rho, 2.0 * s.order));
      if (s.rings > 0) v *= 1.0 + s.rings * std::cos(2.0 * pi * rho * r / s.ring_period_m);
      if (s.gradient > 0) v *= std::max(0.0, 1.0 + s.gradient * (cg * xr + sg * yr) / r);
      if (s.speckle > 0) v *= std::max(0.0, 1.0 + s.speckle * z[i]);
      for (const auto& h : spots) {
        const double ex = x - h[0], ey = y - h[1];
        v += s.hotspot_amp * std::exp(-0.5 * (ex * ex + ey * ey) / (s.hotspot_size_m * s.hotspot_size_m));
      }
      if (s.halo > 0) v += s.halo * std::exp(-0.5 * (xr * xr + yr * yr) / (s.halo_width_m * s.halo_width_m));
      img[i] = std::max(0.0, v);
    }
  }
  return img;
}

const std::vector<std::string>& family_keys() {
  static const std::vector<std::string> k{
      "r_mm",  "order",          "ellipticity", "angle_deg", "offset_mm", "hotspots", "hotspot_size_mm", "hotspot_amp",
      "rings", "ring_period_mm", "speckle",     "grain_um",  "gradient",  "halo",     "halo_width_mm",   "clip_mm"};
  return k;
}

ShapedLaser family_member(const LaserFamily& f, std::size_t k, const std::array<double, kFamilyDimensions>& u) {
  std::map<std::string, double> v;
  const auto& keys = family_keys();
  for (std::size_t d = 0; d < keys.size(); ++d) {
    auto it = f.ranges.find(keys[d]);
    if (it == f.ranges.end()) continue;
    const auto [lo, hi] = it->second;
    // hotspots: an integer uniform over floor(lo) .. floor(hi) (u < 1, so floor(hi) + 1 is never reached)
    if (keys[d] == "hotspots")
      v[keys[d]] = std::floor(lo + u[d] * (std::floor(hi) - lo + 1.0));
    else if (f.log_scale.count(keys[d]) && lo > 0.0 && hi > lo)
      v[keys[d]] = lo * std::exp(u[d] * std::log(hi / lo));
    else
      v[keys[d]] = lo + u[d] * (hi - lo);
  }
  const double phi = 2.0 * pi * u[keys.size()];
  ShapedLaser s;
  auto get = [&](const char* key, double fallback) { return v.count(key) ? v[key] : fallback; };
  s.radius_m = get("r_mm", 1.2) * 1e-3;
  s.order = get("order", s.order);
  s.ellipticity = get("ellipticity", 1.0);
  s.angle_rad = deg_to_rad(get("angle_deg", 0.0));
  const double off = get("offset_mm", 0.0) * 1e-3;
  s.dx_m = off * std::cos(phi);
  s.dy_m = off * std::sin(phi);
  s.hotspots = static_cast<int>(std::min(get("hotspots", 0.0), 50.0));
  s.hotspot_size_m = get("hotspot_size_mm", s.hotspot_size_m * 1e3) * 1e-3;
  s.hotspot_amp = get("hotspot_amp", s.hotspot_amp);
  s.rings = get("rings", 0.0);
  s.ring_period_m = get("ring_period_mm", s.ring_period_m * 1e3) * 1e-3;
  s.speckle = get("speckle", 0.0);
  s.grain_m = get("grain_um", s.grain_m * 1e6) * 1e-6;
  s.gradient = get("gradient", 0.0);
  s.gradient_angle_rad = 2.0 * pi * u[keys.size() + 1];
  s.halo = get("halo", 0.0);
  s.halo_width_m = get("halo_width_mm", s.halo_width_m * 1e3) * 1e-3;
  s.clip_m = get("clip_mm", 0.0) * 1e-3;
  s.seed = splitmix64(f.seed + 0x632be59bd9b4e019ull * (k + 1));
  if (f.pixel_m > 0.0) s.pixel_m = f.pixel_m;
  return s;
}

std::vector<ShapedLaser> draw_family(const LaserFamily& f, const std::string& where) {
  for (const auto& [key, range] : f.ranges) {
    if (std::find(family_keys().begin(), family_keys().end(), key) == family_keys().end()) {
      std::string list;
      for (const auto& k : family_keys()) list += (list.empty() ? "" : ", ") + k;
      throw InputError(where + ": unknown range '" + key + "' (known: " + list + ")");
    }
    if (!(range.first <= range.second) || !std::isfinite(range.first) || !std::isfinite(range.second))
      throw InputError(where + ": " + key + " = [" + fmt(range.first) + ", " + fmt(range.second) +
                       "] is not a range [min, max] of finite numbers with min <= max");
  }
  if (!f.ranges.count("r_mm")) throw InputError(where + ": a laser family needs the range r_mm");
  for (const std::string& key : f.log_scale) {
    if (std::find(family_keys().begin(), family_keys().end(), key) == family_keys().end() || key == "hotspots")
      throw InputError(where + ": log_scale: '" + key + "' is not a continuous range key of the family");
    const auto it = f.ranges.find(key);
    if (it == f.ranges.end())
      throw InputError(where + ": log_scale: '" + key + "' has no range [min, max] to draw in the logarithm");
    if (!(it->second.first > 0.0))
      throw InputError(where + ": log_scale: " + key + " = [" + fmt(it->second.first) + ", " + fmt(it->second.second) +
                       "] must have min > 0 to be drawn in the logarithm");
  }
  if (f.pixel_m != 0.0 && !(f.pixel_m >= 1e-6 && f.pixel_m <= 1e-3))
    throw InputError(where + ": pixel_um = " + fmt(f.pixel_m * 1e6) + " is outside [1, 1000] um");
  std::vector<ShapedLaser> out;
  for (std::size_t k = 0; k < f.count; ++k) {
    std::mt19937_64 rng(splitmix64(splitmix64(f.seed) ^ static_cast<std::uint64_t>(k)));
    std::array<double, kFamilyDimensions> u{};
    for (double& x : u) x = uniform(rng);  // one draw per key, in a fixed order, used or not; then the two angles
    out.push_back(family_member(f, k, u));
  }
  return out;
}

}  // namespace photoinj::physics
