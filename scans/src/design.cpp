// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/scans/design.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "photoinj/common/error.hpp"
#include "photoinj/physics/quasirandom.hpp"

namespace photoinj::scans {
namespace {

/// A uniform double in [0, 1) from 53 bits.
double unit(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

/// An integer uniform in [0, bound) by rejection (Lemire 2019's threshold): portable, unlike
/// std::uniform_int_distribution, whose algorithm the standard leaves to the library.
std::uint64_t below(std::mt19937_64& rng, std::uint64_t bound) {
  const std::uint64_t threshold = (0 - bound) % bound;  // 2^64 mod bound: the values that would bias the modulo
  for (;;) {
    const std::uint64_t r = rng();
    if (r >= threshold) return r % bound;
  }
}

/// Dimension d of a Latin hypercube of n points into out (stride `stride`): a Fisher-Yates permutation of the
/// strata and a jitter inside each, from a stream of its own for (seed, d).
void latin_dimension(std::size_t n, std::size_t d, std::uint64_t seed, double* out, std::size_t stride) {
  std::mt19937_64 rng(physics::splitmix64(physics::splitmix64(seed) ^ (0x9e3779b97f4a7c15ull * (d + 1))));
  std::vector<std::size_t> stratum(n);
  std::iota(stratum.begin(), stratum.end(), std::size_t{0});
  for (std::size_t i = n; i > 1; --i) std::swap(stratum[i - 1], stratum[below(rng, i)]);
  const double inv_n = 1.0 / static_cast<double>(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double u = (static_cast<double>(stratum[i]) + unit(rng)) * inv_n;
    out[i * stride] = std::min(u, std::nextafter(1.0, 0.0));  // rounding must not reach 1
  }
}

}  // namespace

SampleMethod parse_sample_method(const std::string& name, const std::string& where) {
  if (name == "lhs") return SampleMethod::LatinHypercube;
  if (name == "sobol") return SampleMethod::Sobol;
  throw InputError(where + ": must be \"lhs\" (a Latin hypercube) or \"sobol\", got \"" + name + "\"");
}

const char* to_string(SampleMethod method) { return method == SampleMethod::Sobol ? "sobol" : "lhs"; }

std::vector<double> sample_design(SampleMethod method, std::size_t n, std::size_t dims, std::uint64_t seed) {
  std::vector<double> out(n * dims);
  if (n == 0 || dims == 0) return out;
  std::size_t first_latin = 0;
  if (method == SampleMethod::Sobol) {
    if (n > 0xffffffffull) throw Error("sample_design: a Sobol' design holds at most 2^32 - 1 points");
    const int sobol_dims = static_cast<int>(std::min<std::size_t>(dims, physics::ScrambledSobol::max_dimensions));
    const physics::ScrambledSobol sobol(sobol_dims, physics::splitmix64(seed ^ 0x50b01ull));
    for (std::size_t i = 0; i < n; ++i)
      for (int d = 0; d < sobol_dims; ++d)
        out[i * dims + static_cast<std::size_t>(d)] = sobol(static_cast<std::uint32_t>(i), d);
    first_latin = static_cast<std::size_t>(sobol_dims);
  }
  for (std::size_t d = first_latin; d < dims; ++d) latin_dimension(n, d, seed, out.data() + d, dims);
  return out;
}

}  // namespace photoinj::scans
