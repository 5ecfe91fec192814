// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/fieldmaps/impactt_io.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "photoinj/common/error.hpp"
#include "photoinj/common/numbers.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/common/units.hpp"

namespace photoinj::fieldmaps {

AxisDerivs FourierSeries::eval(double z) const {
  AxisDerivs d;
  if (coefficients.empty() || !(period_m > 0.0)) return d;
  const double k = 2.0 * constants::pi / period_m;
  const double zeta = z - (z0_m + 0.5 * period_m);
  d.f = 0.5 * coefficients[0];
  for (std::size_t j = 1; j <= harmonics(); ++j) {
    const double a = coefficients[2 * j - 1], b = coefficients[2 * j];
    const double kj = k * static_cast<double>(j), c = std::cos(kj * zeta), s = std::sin(kj * zeta);
    d.f += a * c + b * s;
    d.d1 += kj * (b * c - a * s);
  }
  return d;
}

FourierFit fit_fourier_series(const AxisProfile& profile, const FourierFitRequest& rq) {
  if (profile.empty()) throw InputError("Fourier series: the profile is empty");
  FourierFit fit;
  const double zmin = profile.z_min(), zmax = profile.z_max(), span = zmax - zmin;
  // A profile that vanishes at both ends continues periodically without a jump; any other is extended evenly about
  // its start first (continuous at every period boundary, whatever its end values).
  fit.mirrored =
      std::abs(profile.eval(zmin).f) > 0.5 * rq.tolerance || std::abs(profile.eval(zmax).f) > 0.5 * rq.tolerance;
  FourierSeries& s = fit.series;
  s.z1_m = zmax;
  s.period_m = fit.mirrored ? 2.0 * span : span;
  s.z0_m = zmax - s.period_m;
  // The periodic function on [z0, z0 + L): the profile, or its even extension about z_min.
  auto f = [&](double z) { return profile.eval(fit.mirrored && z < zmin ? 2.0 * zmin - z : z).f; };
  const std::size_t hmax = rq.harmonics > 0 ? rq.harmonics : rq.max_harmonics;
  const std::size_t m = std::max<std::size_t>(4096, 16 * (2 * hmax + 1));  // trapezoid nodes over one period
  const double dz = s.period_m / static_cast<double>(m), k = 2.0 * constants::pi / s.period_m;
  const double zc = s.z0_m + 0.5 * s.period_m;
  std::vector<double> fz(m), zeta(m);
  for (std::size_t i = 0; i < m; ++i) {
    const double z = s.z0_m + dz * static_cast<double>(i);
    fz[i] = f(z);
    zeta[i] = z - zc;
  }
  // The partial sums' error on the profile's own range (8 points per shortest wavelength of hmax), harmonic by
  // harmonic; c_j = (2/L) sum_i f_i cos(k j zeta_i) dz, and likewise with sin (the periodic trapezoidal rule).
  const std::size_t nc =
      std::max<std::size_t>(2000, static_cast<std::size_t>(std::ceil(8.0 * double(hmax) * span / s.period_m)));
  std::vector<double> zeta_check(nc), partial(nc), target(nc);
  for (std::size_t i = 0; i < nc; ++i) {
    const double z = zmin + span * static_cast<double>(i) / static_cast<double>(nc - 1);
    zeta_check[i] = z - zc;
    target[i] = profile.eval(z).f;
  }
  auto coefficient = [&](std::size_t j, double& a, double& b) {
    a = b = 0.0;
    for (std::size_t i = 0; i < m; ++i) {
      const double ph = k * static_cast<double>(j) * zeta[i];
      a += fz[i] * std::cos(ph);
      b += fz[i] * std::sin(ph);
    }
    a *= 2.0 * dz / s.period_m;
    b *= 2.0 * dz / s.period_m;
  };
  auto max_error = [&] {
    double e = 0.0;
    for (std::size_t i = 0; i < nc; ++i) e = std::max(e, std::abs(partial[i] - target[i]));
    return e;
  };
  std::vector<double> coef;
  double a0 = 0.0, b0 = 0.0;
  coefficient(0, a0, b0);
  coef.push_back(a0);
  std::fill(partial.begin(), partial.end(), 0.5 * a0);
  double err = max_error();
  for (std::size_t j = 1; j <= hmax; ++j) {
    if (rq.harmonics == 0 && err <= rq.tolerance) break;
    double a = 0.0, b = 0.0;
    coefficient(j, a, b);
    coef.push_back(a);
    coef.push_back(b);
    for (std::size_t i = 0; i < nc; ++i) {
      const double ph = k * static_cast<double>(j) * zeta_check[i];
      partial[i] += a * std::cos(ph) + b * std::sin(ph);
    }
    err = max_error();
  }
  if (rq.harmonics == 0 && err > rq.tolerance) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "Fourier series: %zu harmonics leave an error of %.3g, above the tolerance %.3g",
                  hmax, err, rq.tolerance);
    throw InputError(buf);
  }
  s.coefficients = std::move(coef);
  fit.max_error = err;
  return fit;
}

namespace {

void append_series(std::string& text, const FourierSeries& s) {
  char buf[64];
  auto line = [&](double v) {
    const int n = std::snprintf(buf, sizeof buf, "%.17g\n", v);
    text.append(buf, static_cast<std::size_t>(n));
  };
  if (s.coefficients.empty()) {
    line(1.0);
    line(s.z0_m);
    line(s.z1_m);
    line(s.period_m);
    line(0.0);
    return;
  }
  line(static_cast<double>(s.coefficients.size()));
  line(s.z0_m);
  line(s.z1_m);
  line(s.period_m);
  for (double c : s.coefficients) line(c);
}

}  // namespace

void write_impactt_rfdata(const std::string& path, const FourierSeries& ez, const FourierSeries& bz) {
  std::string text;
  append_series(text, ez);
  append_series(text, bz);
  write_text_atomically(path, text);
}

void read_impactt_rfdata(const std::string& path, FourierSeries& ez, FourierSeries& bz) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open the IMPACT-T rfdata file");
  std::vector<double> v;
  std::vector<std::size_t> lines;
  std::string line;
  std::size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    std::istringstream ls(line);
    for (std::string tok; ls >> tok;) {
      double x = 0.0;  // Fortran writes 1.0D+00
      if (!parse_finite_number(tok, x, FortranExponent::Accept))
        throw InputError(path + ":" + std::to_string(lineno) + ": '" + tok + "' is not a finite number");
      v.push_back(x);
      lines.push_back(lineno);
    }
  }
  std::size_t pos = 0;
  auto read_series = [&](FourierSeries& s, const char* what) {
    if (v.size() < pos + 4)
      throw InputError(path + ": the " + std::string(what) + " block's header (n z0 z1 L) is incomplete");
    const double n = v[pos];
    const std::string where = path + ":" + std::to_string(lines[pos]);
    if (n < 1 || n != std::floor(n) || static_cast<std::size_t>(n) % 2 == 0)
      throw InputError(where + ": the " + std::string(what) +
                       " coefficient count must be odd and positive (c0 and cos/sin pairs), not " + std::to_string(n));
    s.z0_m = v[pos + 1];
    s.z1_m = v[pos + 2];
    s.period_m = v[pos + 3];
    if (!(s.period_m > 0.0)) throw InputError(where + ": the " + std::string(what) + " period L must be > 0");
    const std::size_t cnt = static_cast<std::size_t>(n);
    if (v.size() < pos + 4 + cnt)
      throw InputError(path + ": the " + std::string(what) + " block announces " + std::to_string(cnt) +
                       " coefficients, the file has " + std::to_string(v.size() - pos - 4));
    s.coefficients.assign(v.begin() + static_cast<std::ptrdiff_t>(pos + 4),
                          v.begin() + static_cast<std::ptrdiff_t>(pos + 4 + cnt));
    pos += 4 + cnt;
  };
  read_series(ez, "Ez");
  read_series(bz, "Bz");
  if (pos != v.size())
    throw InputError(path + ":" + std::to_string(lines[pos]) + ": " + std::to_string(v.size() - pos) +
                     " numbers after the Bz block");
}

}  // namespace photoinj::fieldmaps
