// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj sheet-model`: the 1-D sheet model of space-charge-limited emission (physics/sheet_model.hpp) in the
// beamline's auto-phased gun: the fraction of a laser pulse's charge that its own field turns back to the cathode, in
// the limit of a spot much wider than the distance the bunch moves while the laser is on.
#include <cstdio>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/autophase.hpp"
#include "photoinj/physics/laser.hpp"
#include "photoinj/physics/sheet_model.hpp"

namespace {

struct SheetArgs {
  std::string beamline = "fast";
  double phase_deg = 0.0;
  double charge_C = 1e-9;
  std::string laser = "tophat:r=1.2mm";
  double charge_per_area_C_m2 = 0.0;
  std::size_t sheets = 4000;
  int rings = 0;
  bool json = false;
};

void run(const SheetArgs& a) {
  using namespace photoinj;
  if (!(a.phase_deg >= -180.0 && a.phase_deg <= 180.0))
    throw InputError("--phase: must be in [-180, 180] deg, got " + std::to_string(a.phase_deg));
  double sigma = a.charge_per_area_C_m2, radius_m = 0.0;
  if (a.rings < 0) throw InputError("--rings: must be >= 0, got " + std::to_string(a.rings));
  if (a.rings > 0 && sigma != 0.0)
    throw InputError("--rings: averages over the disc of a tophat:r=R --laser, not over a --charge-per-area");
  if (sigma == 0.0) {
    const auto spec = physics::LaserSpec::parse(a.laser);
    if (spec.kind != physics::LaserSpec::Kind::TopHat)
      throw InputError("--laser: the sheet model needs a charge per area: a tophat:r=R spot, or --charge-per-area");
    if (!(a.charge_C > 0.0)) throw InputError("--charge: must be > 0 C");
    sigma = a.charge_C / (constants::pi * spec.radius_m * spec.radius_m);
    radius_m = spec.radius_m;
  }
  if (!(sigma > 0.0)) throw InputError("--charge-per-area: must be > 0 C/m^2");
  auto beamline = fieldmaps::load_beamline(a.beamline);
  const physics::TrackingConfig config = physics::TrackingConfig::from_beamline(beamline);
  // Only the gun matters (cavities starting beyond the first millimetre are left unphased).
  const auto phases = physics::autophase(beamline, a.phase_deg, config, 1e-3);
  physics::SheetModelRequest req;
  req.charge_per_area_C_m2 = sigma;
  req.sigma_t_s = config.emission.sigma_t_s;
  req.cut_sigmas = config.emission.cut_sigmas;
  req.kinetic_energy_eV = config.emission.kinetic_energy_eV;
  req.sheets = a.sheets;
  const auto r = physics::sheet_model(req, beamline);
  const double over_disc = a.rings > 0 ? physics::sheet_model_over_disc(req, beamline, radius_m, a.rings) : 0.0;
  if (a.json) {
    nlohmann::ordered_json j;
    j["phase_deg"] = a.phase_deg;
    j["crest_phase_deg"] = phases.has_gun ? phases.gun_crest_rad * 180.0 / constants::pi : 0.0;
    j["charge_per_area_C_m2"] = sigma;
    j["sigma_over_eps0_V_m"] = sigma / constants::epsilon0_F_per_m;
    j["sheets"] = a.sheets;
    j["returned_fraction"] = r.returned_fraction;
    j["peak_surface_field_V_m"] = r.peak_surface_field_V_m;
    if (a.rings > 0) {
      j["rings"] = a.rings;
      j["returned_fraction_over_disc"] = over_disc;
    }
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::printf("sheet model, %s gun at %+.3f deg from crest, sigma = %.4g C/m^2 (sigma/eps0 = %.4g MV/m), %zu sheets\n",
              beamline.name.c_str(), a.phase_deg, sigma, sigma / constants::epsilon0_F_per_m * 1e-6, a.sheets);
  std::printf("returned to the cathode: %.4f of the charge\n", r.returned_fraction);
  if (a.rings > 0)
    std::printf("over the disc (%d rings of equal area, each in the field at its radius): %.4f of the charge\n",
                a.rings, over_disc);
}

void setup(CLI::App& root) {
  auto a = std::make_shared<SheetArgs>();
  CLI::App* cmd = root.add_subcommand(
      "sheet-model",
      "The 1-D sheet model of space-charge-limited emission: the fraction of the charge that its own field (with "
      "its image in the cathode) turns back, for a spot much wider than the distance the bunch moves while the laser "
      "is on. Charge sheets leave the cathode with the beamline's emission time profile in the auto-phased gun's "
      "on-axis field; each feels the charge in front of it over eps0 (docs/spacecharge.md).");
  cmd->add_option("--beamline", a->beamline, "Beamline: a TOML file or a built-in name")->capture_default_str();
  cmd->add_option("--phase", a->phase_deg, "Gun phase from crest, deg (as track --phase)")->capture_default_str();
  cmd->add_option("--charge", a->charge_C, "Bunch charge, C (with --laser)")->capture_default_str();
  cmd->add_option("--laser", a->laser, "A top-hat spot tophat:r=R: the charge per area is charge / (pi R^2)")
      ->capture_default_str();
  cmd->add_option("--charge-per-area", a->charge_per_area_C_m2,
                  "Charge per area, C/m^2 (instead of --charge and --laser)");
  cmd->add_option("--sheets", a->sheets, "Number of sheets")->check(CLI::PositiveNumber)->capture_default_str();
  cmd->add_option(
         "--rings", a->rings,
         "Also the mean over this many rings of equal area of the tophat spot, each its own sheet model in "
         "the gun's field at its radius (the field of an RF gun varies with r), as returned_fraction_over_disc; "
         "0: the axis only")
      ->capture_default_str();
  cmd->add_flag("--json", a->json, "Print one JSON object");
  cmd->callback([a] { run(*a); });
}

static photoinj::cli::Registration reg(35, &setup);

}  // namespace
