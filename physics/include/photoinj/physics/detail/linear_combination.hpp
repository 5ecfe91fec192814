#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The integrator's vector linear combination, compiled with the project's optimization.
//
// ARKODE's explicit Runge-Kutta step forms every stage input and the solution and its embedding as linear
// combinations of the stage derivatives (N_VLinearCombination). Debian's SUNDIALS 6.4 library is built without
// optimization (its N_VLinearCombination_Serial keeps the loop index in memory), and that one function took 45% of
// a cc2_window scan point (perf, docs/perf/tracker.md). This is the same computation, in the same order, so the
// results are bit for bit the library's (tested against it); the tracker installs it in its state vectors.

#include <cstddef>

namespace photoinj::physics::detail {

/// z = sum_{i < nvec} c[i] X[i] over n doubles, exactly as SUNDIALS 6.4's N_VLinearCombination_Serial computes it
/// for nvec >= 3: X[0] may be z (then z is scaled by c[0] in place, not at all when c[0] == 1), then
/// z[j] += c[i] X[i][j] for i = 1, 2, ... in turn. No X[i] with i >= 1 may be z (the caller checks). Compiled
/// without floating-point contraction, so no build option turns a multiply-add into an FMA with other rounding.
void linear_combination(int nvec, const double* c, const double* const* X, double* z, std::size_t n);

}  // namespace photoinj::physics::detail
