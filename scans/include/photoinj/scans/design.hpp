#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Space-filling designs for sampled scans (docs/formats.md, "Scan file", [sampled]): n points in the unit cube
// [0, 1)^d from a seed, the same bits on every platform and for any thread, shard or rank count (a design is a
// function of (method, n, d, seed) alone and is computed whole, before any point runs).
//
// Latin hypercube (McKay, Beckman & Conover, Technometrics 21 (1979) 239): in every dimension the n points fall one
// in each of the n equal strata, in an independent random order, jittered inside their stratum. Every one-dimensional
// projection is stratified whatever d, which is what a surrogate's training set needs in many image parameters at
// once. Sobol' (the Owen-scrambled sequence of the quiet start, physics/quasirandom.hpp) fills its first eight
// dimensions jointly with low discrepancy; dimensions beyond its eight are padded with a Latin hypercube (Owen's
// "padding", A. B. Owen, "Latin supercube sampling", ACM TOMACS 8 (1998) 71).
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace photoinj::scans {

enum class SampleMethod {
  LatinHypercube,  ///< "lhs"
  Sobol,           ///< "sobol"
};

/// "lhs" or "sobol"; InputError naming `where` otherwise.
SampleMethod parse_sample_method(const std::string& name, const std::string& where);
const char* to_string(SampleMethod method);

/// n points of `dims` coordinates in [0, 1), row-major (point i, dimension d at i * dims + d). Different seeds give
/// independent designs. Sobol' requires n < 2^32.
std::vector<double> sample_design(SampleMethod method, std::size_t n, std::size_t dims, std::uint64_t seed);

}  // namespace photoinj::scans
