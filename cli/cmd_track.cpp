// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj track`: one tracker run (auto-phasing, cathode emission or a beam file, tracking, beam parameters at
// the screens), as docs/formats.md specifies; --json prints the documented object (workflows/track_report.hpp).
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "command.hpp"
#include "photoinj/common/error.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/simulation.hpp"
#include "photoinj/workflows/track_report.hpp"

namespace {

struct TrackArgs {
  std::string beamline = "fast";
  photoinj::physics::TrackSettings s;
  std::string space_charge = "on";
  std::string sampling;  ///< "" = the beamline's [tracking] sampling
  std::string screens;
  std::string dump_format = "openpmd";
  bool json = false;
};

std::vector<std::string> split_commas(const std::string& text) {
  std::vector<std::string> out;
  if (text.empty()) return out;
  std::size_t start = 0;
  while (true) {
    auto pos = text.find(',', start);
    out.push_back(text.substr(start, pos == std::string::npos ? std::string::npos : pos - start));
    if (pos == std::string::npos) break;
    start = pos + 1;
  }
  return out;
}

void run(TrackArgs& a) {
  using namespace photoinj;
  auto& s = a.s;
  if (a.space_charge == "on")
    s.space_charge = true;
  else if (a.space_charge == "off")
    s.space_charge = false;
  else
    throw InputError("--space-charge: expected on or off, got '" + a.space_charge + "'");
  if (!a.sampling.empty()) s.sampling = physics::parse_sampling(a.sampling, "--sampling");
  s.screens = split_commas(a.screens);
  s.dump_format = physics::parse_particle_format(a.dump_format, "--dump-format");
  s.verbose = cli::global().verbose;
  const fieldmaps::Beamline beamline = fieldmaps::load_beamline(a.beamline);
  const physics::TrackResult r = physics::simulate(beamline, s);

  if (a.json) {
    std::cout << workflows::track_json(s, r, beamline.name).dump(2) << "\n";
    return;
  }
  std::printf("beamline %s, phase %+.3f deg from crest (gun crest %.4f deg), solenoid %.4f, laser %s\n",
              beamline.name.c_str(), s.phase_deg, r.crest_phase_deg, s.solenoid,
              s.beam_file.empty() ? s.laser.c_str() : ("beam file " + s.beam_file).c_str());
  std::printf("%-10s %7s %9s %11s %11s %8s %8s %9s %9s %11s %10s %10s %10s %11s\n", "screen", "z_m", "n", "emit_nx_m",
              "emit_ny_m", "alpha_x", "alpha_y", "beta_x_m", "beta_y_m", "energy_MeV", "sigma_x_m", "sigma_y_m",
              "sigma_t_s", "charge_C");
  for (const auto& p : r.screens)
    std::printf("%-10s %7.3f %9.0f %11.4e %11.4e %8.3f %8.3f %9.4f %9.4f %11.5f %10.4e %10.4e %10.4e %11.4e\n",
                p.name.c_str(), p.z_m, p.n_particles, p.emit_nx_m, p.emit_ny_m, p.alpha_x, p.alpha_y, p.beta_x_m,
                p.beta_y_m, p.energy_MeV, p.sigma_x_m, p.sigma_y_m, p.sigma_t_s, p.charge_C);
  std::printf("reference particle kinetic energy:");
  for (const auto& p : r.screens) {
    auto it = r.reference_energy_MeV.find(p.name);
    std::printf(" %s %.5f MeV", p.name.c_str(), it == r.reference_energy_MeV.end() ? NAN : it->second);
  }
  std::printf("\nlost before the last screen:");
  if (r.lost.empty()) std::printf(" none");
  for (const auto& [cause, count] : r.lost) std::printf(" %s %zu", cause.c_str(), count);
  std::printf("\nwall %.3f s\n", r.wall_s);
}

void setup(CLI::App& root) {
  auto a = std::make_shared<TrackArgs>();
  CLI::App* cmd = root.add_subcommand(
      "track",
      "Track one setting: auto-phase the RF cavities with the reference particle, emit macroparticles from the "
      "cathode (or start from --beam), track them with the Lorentz force through the beamline's fields, and print "
      "the beam parameters where the particles cross each screen (openPMD-beamphysics definitions).");
  cmd->add_option("--beamline", a->beamline, "Beamline: a TOML file or a built-in name (fast, drift)")
      ->capture_default_str();
  cmd->add_option("--phase", a->s.phase_deg,
                  "Gun phase from crest, deg, in [-180, 180]. 0 = crest (maximum kinetic energy of the reference "
                  "particle at the gun-exit screen). Sign: the phase is added to the crest phase in "
                  "Ez = E0 f(z) cos(w t + phase), so POSITIVE = the bunch is launched LATER than crest (the RF is "
                  "further along its cycle when the bunch centre leaves the cathode); negative = earlier.")
      ->capture_default_str();
  cmd->add_option("--solenoid", a->s.solenoid,
                  "Relative solenoid strength, > 0; 1 = nominal (FAST: peak Bz 0.18 T); the bucking coil follows")
      ->capture_default_str();
  cmd->add_option("--laser", a->s.laser,
                  "Laser spot: tophat:r=0.6mm | gaussian:sx=0.6mm,sy=1.2mm[,cut=3] | image:PATH[,pixel=20um] | "
                  "image:FILE.h5:/dataset[,pixel=..]; images may add background=B (subtracted) and threshold=F "
                  "(pixels below F x max are zeroed)")
      ->capture_default_str();
  cmd->add_option("--particles", a->s.particles, "Number of macroparticles (>= 1)")
      ->check(photoinj::cli::unsigned_integer())
      ->capture_default_str();
  cmd->add_option("--max-particles", a->s.max_particles,
                  "Refuse more macroparticles than this (--particles, or the particles of --beam), before anything "
                  "is allocated; a run whose particles would need more than half of the machine's memory is "
                  "refused anyway")
      ->check(photoinj::cli::unsigned_integer())
      ->capture_default_str();
  cmd->add_option("--charge", a->s.charge_C, "Bunch charge, C (> 0); each macroparticle carries charge/particles")
      ->capture_default_str();
  cmd->add_option("--seed", a->s.seed,
                  "Seed of the emission: the scramble of the quiet sample, or the pseudo-random streams (same seed: "
                  "same particles, any thread count); 0..18446744073709551615")
      ->check(photoinj::cli::unsigned_integer())
      ->capture_default_str();
  cmd->add_option("--sampling", a->sampling,
                  "Cathode sample: quiet (an Owen-scrambled Sobol' sequence through each coordinate's inverse "
                  "distribution: smooth at any particle count) or random (pseudo-random draws). Default: the "
                  "beamline's [tracking] sampling, quiet unless it says otherwise")
      ->check(CLI::IsMember({"quiet", "random"}));
  cmd->add_option("--space-charge", a->space_charge, "Space charge: on or off")
      ->check(CLI::IsMember({"on", "off"}))
      ->capture_default_str();
  cmd->add_option("--beam", a->s.beam_file,
                  "Start from this particle file instead of cathode emission: openPMD-beamphysics HDF5 (also as "
                  "openPMD-beamphysics 0.9.x writes it) or an ASTRA distribution (ten columns, reference particle "
                  "first), told apart by the HDF5 signature (or a .h5 or .hdf5 name); positions, momenta, times and "
                  "charges as given");
  cmd->add_option("--screens", a->screens,
                  "Comma-separated screens: beamline screen names or NAME@Z (z in m, or with a unit: end@1.0, "
                  "s@50cm). Default: every screen of the beamline. Tracking stops at the last one.");
  cmd->add_option("--dump", a->s.dump_dir,
                  "Write one openPMD-beamphysics HDF5 file per screen, DIR/<screen>.h5, with every particle and its "
                  "status (1 alive, 2 cathode, 3 aperture, 4 integrator failure, 5 step limit, 6 time limit); each "
                  "is written beside and renamed, never over an input (--beam, --beamline) or a non-regular file");
  cmd->add_option("--dump-format", a->dump_format,
                  "Format of the --dump files: openpmd (DIR/<screen>.h5, every particle) or astra (DIR/<screen>.astra, "
                  "ASTRA's ten-column distribution of the transmitted particles, reference particle first)")
      ->check(CLI::IsMember({"openpmd", "astra"}))
      ->capture_default_str();
  cmd->add_option(
         "--energy-window", a->s.energy_window,
         "Relative energy acceptance of the screen parameters, in [0, 1): only particles within this fraction "
         "of the median kinetic energy count (0, the default: the whole transmitted beam). Tracking is "
         "unchanged; it cuts particles far off the median energy, which can dominate a whole beam's rms emittance")
      ->capture_default_str();
  cmd->add_flag("--json", a->json, "Print one JSON object (settings, reference, screens, lost, wall_s) on stdout");
  cmd->callback([a] { run(*a); });
}

static photoinj::cli::Registration reg(30, &setup);

}  // namespace
