// SPDX-License-Identifier: GPL-3.0-or-later
// Laser spec parsing and the 2-D cathode density (temporary: bodies land shortly; every symbol links).
#include "photoinj/physics/laser.hpp"

#include "photoinj/common/error.hpp"

namespace photoinj::physics {

LaserSpec LaserSpec::parse(std::string_view) { throw Error("LaserSpec::parse: not yet implemented"); }
LaserDensity LaserDensity::from_spec(const LaserSpec&) { throw Error("LaserDensity::from_spec: not yet implemented"); }
double LaserDensity::density(double, double) const { throw Error("LaserDensity::density: not yet implemented"); }
double LaserDensity::extent_m() const { throw Error("LaserDensity::extent_m: not yet implemented"); }
void LaserDensity::sample(std::mt19937_64&, std::size_t, std::vector<double>&) const {
  throw Error("LaserDensity::sample: not yet implemented");
}
std::vector<float> LaserDensity::render(int, double) const { throw Error("LaserDensity::render: not yet implemented"); }

}  // namespace photoinj::physics
