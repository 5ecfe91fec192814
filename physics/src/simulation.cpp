// SPDX-License-Identifier: GPL-3.0-or-later
// One tracker run (temporary: the body lands shortly; every symbol links).
#include "photoinj/physics/simulation.hpp"

#include "photoinj/common/error.hpp"

namespace photoinj::physics {

double parameter(const BeamParameters& p, const std::string& key) {
  if (key == "n_particles") return p.n_particles;
  if (key == "emit_nx_m") return p.emit_nx_m;
  if (key == "emit_ny_m") return p.emit_ny_m;
  if (key == "alpha_x") return p.alpha_x;
  if (key == "alpha_y") return p.alpha_y;
  if (key == "beta_x_m") return p.beta_x_m;
  if (key == "beta_y_m") return p.beta_y_m;
  if (key == "energy_MeV") return p.energy_MeV;
  if (key == "sigma_x_m") return p.sigma_x_m;
  if (key == "sigma_y_m") return p.sigma_y_m;
  if (key == "sigma_t_s") return p.sigma_t_s;
  if (key == "charge_C") return p.charge_C;
  throw InputError("unknown beam parameter '" + key + "'");
}

TrackResult simulate(const fieldmaps::Beamline&, const TrackSettings&) {
  throw Error("physics::simulate: not yet implemented");
}

}  // namespace photoinj::physics
