// SPDX-License-Identifier: GPL-3.0-or-later
// TrackingConfig: parsed in this one place from a beamline's [tracking] table (unknown keys rejected).
#include "photoinj/physics/tracking_config.hpp"

#include <cmath>
#include <map>

#include "photoinj/fieldmaps/beamline.hpp"

namespace photoinj::physics {

namespace {
const std::map<std::string, std::string>& erk_aliases() {
  static const std::map<std::string, std::string> m{{"verner-8-5-6", "ARKODE_VERNER_8_5_6"},
                                                    {"fehlberg-13-7-8", "ARKODE_FEHLBERG_13_7_8"},
                                                    {"dormand-prince-7-4-5", "ARKODE_DORMAND_PRINCE_7_4_5"},
                                                    {"cash-karp-6-4-5", "ARKODE_CASH_KARP_6_4_5"},
                                                    {"fehlberg-6-4-5", "ARKODE_FEHLBERG_6_4_5"},
                                                    {"zonneveld-5-3-4", "ARKODE_ZONNEVELD_5_3_4"},
                                                    {"bogacki-shampine-4-2-3", "ARKODE_BOGACKI_SHAMPINE_4_2_3"}};
  return m;
}
bool known_erk_name(const std::string& name) {
  for (const auto& [alias, full] : erk_aliases())
    if (name == alias || name == full) return true;
  return false;
}
}  // namespace

const char* sampling_name(Sampling s) { return s == Sampling::Quiet ? "quiet" : "random"; }

Sampling parse_sampling(const std::string& text, const std::string& where) {
  if (text == "quiet") return Sampling::Quiet;
  if (text == "random") return Sampling::Random;
  throw InputError(where + ": must be \"quiet\" or \"random\", got \"" + text + "\"");
}

const char* sc_coupling_name(ScCoupling c) { return c == ScCoupling::Linear ? "linear" : "constant"; }

std::string TrackingConfig::erk_table_name() const {
  auto it = erk_aliases().find(erk_table);
  return it != erk_aliases().end() ? it->second : erk_table;
}

namespace {
/// The first out-of-range value as (key, reason), or an empty key when all are fine.
std::pair<std::string, std::string> first_problem(const TrackingConfig& c) {
  auto bad_positive = [](double v) { return !(v > 0.0) || !std::isfinite(v); };
  auto bad_nonneg = [](double v) { return !(v >= 0.0) || !std::isfinite(v); };
  if (!known_erk_name(c.erk_table))
    return {"erk_table", "'" + c.erk_table +
                             "' is not one of verner-8-5-6, fehlberg-13-7-8, dormand-prince-7-4-5, cash-karp-6-4-5, "
                             "fehlberg-6-4-5, zonneveld-5-3-4, bogacki-shampine-4-2-3 (or their ARKODE_ names)"};
  if (c.adams_max_order < 1 || c.adams_max_order > 12) return {"adams_max_order", "must be in 1..12"};
  if (c.group_size < 1 || c.group_size > 4096) return {"group_size", "must be in 1..4096"};
  if (bad_positive(c.rtol) || c.rtol >= 1e-2) return {"rtol", "must be in (0, 1e-2)"};
  if (bad_positive(c.atol_position_m)) return {"atol_position_m", "must be positive"};
  if (bad_positive(c.atol_momentum)) return {"atol_momentum", "must be positive"};
  if (bad_positive(c.max_step_m)) return {"max_step_m", "must be positive"};
  if (bad_nonneg(c.initial_step_m)) return {"initial_step_m", "must be >= 0"};
  if (c.max_steps < 1) return {"max_steps", "must be >= 1"};
  if (bad_positive(c.max_time_s)) return {"max_time_s", "must be positive"};
  if (bad_positive(c.emission.sigma_t_s)) return {"emission_sigma_t_s", "must be positive"};
  if (bad_positive(c.emission.cut_sigmas)) return {"emission_cut_sigmas", "must be positive"};
  if (bad_nonneg(c.emission.kinetic_energy_eV)) return {"emission_energy_eV", "must be >= 0"};
  if (bad_positive(c.sc_interval_s)) return {"sc_interval_s", "must be positive"};
  if (bad_positive(c.sc_interval_max_s) || c.sc_interval_max_s < c.sc_interval_s)
    return {"sc_interval_max_s", "must be positive and >= sc_interval_s"};
  if (bad_positive(c.sc_emission_interval_s)) return {"sc_emission_interval_s", "must be positive"};
  if (!std::isfinite(c.sc_emission_limit_ratio) || c.sc_emission_limit_ratio < 0.0 || c.sc_emission_limit_ratio > 1.0)
    return {"sc_emission_limit_ratio", "must be in [0, 1]"};
  if (bad_positive(c.sc_emission_limit_interval_s) || c.sc_emission_limit_interval_s > c.sc_emission_interval_s)
    return {"sc_emission_limit_interval_s", "must be positive and <= sc_emission_interval_s"};
  if (c.phase_scan_points < 8) return {"phase_scan_points", "must be >= 8"};
  if (bad_positive(c.phase_tolerance_deg)) return {"phase_tolerance_deg", "must be positive"};
  return {};
}
}  // namespace

void TrackingConfig::validate(const std::string& where) const {
  auto [key, reason] = first_problem(*this);
  if (!key.empty()) throw InputError(where + ": key '" + key + "': " + reason);
}

TrackingConfig TrackingConfig::parse(ConfigTable& t) {
  TrackingConfig c;
  const std::string method = t.get<std::string>("method", "erk");
  if (method == "erk")
    c.method = Method::ERK;
  else if (method == "cvode-adams")
    c.method = Method::CVODEAdams;
  else
    t.fail("method", "must be \"erk\" or \"cvode-adams\", got \"" + method + "\"");
  c.erk_table = t.get<std::string>("erk_table", c.erk_table);
  if (!known_erk_name(c.erk_table)) t.fail("erk_table", "unknown ERK table \"" + c.erk_table + "\"");
  c.adams_max_order = static_cast<int>(t.get<std::int64_t>("adams_max_order", c.adams_max_order));
  c.group_size = static_cast<int>(t.get<std::int64_t>("group_size", c.group_size));
  c.rtol = t.get<double>("rtol", c.rtol);
  c.atol_position_m = t.get<double>("atol_position_m", c.atol_position_m);
  c.atol_momentum = t.get<double>("atol_momentum", c.atol_momentum);
  c.max_step_m = t.get<double>("max_step_m", c.max_step_m);
  c.initial_step_m = t.get<double>("initial_step_m", c.initial_step_m);
  c.max_steps = t.get<std::int64_t>("max_steps", c.max_steps);
  c.max_time_s = t.get<double>("max_time_s", c.max_time_s);
  if (auto sampling = t.optional<std::string>("sampling")) {
    if (*sampling != "quiet" && *sampling != "random")
      t.fail("sampling", "must be \"quiet\" or \"random\", got \"" + *sampling + "\"");
    c.emission.sampling = parse_sampling(*sampling, "sampling");
  }
  c.emission.sigma_t_s = t.get<double>("emission_sigma_t_s", c.emission.sigma_t_s);
  c.emission.cut_sigmas = t.get<double>("emission_cut_sigmas", c.emission.cut_sigmas);
  c.emission.kinetic_energy_eV = t.get<double>("emission_energy_eV", c.emission.kinetic_energy_eV);
  c.sc_interval_s = t.get<double>("sc_interval_s", c.sc_interval_s);
  c.sc_interval_max_s = t.get<double>("sc_interval_max_s", c.sc_interval_max_s);
  c.sc_emission_interval_s = t.get<double>("sc_emission_interval_s", c.sc_emission_interval_s);
  c.sc_emission_limit_ratio = t.get<double>("sc_emission_limit_ratio", c.sc_emission_limit_ratio);
  c.sc_emission_limit_interval_s = t.get<double>("sc_emission_limit_interval_s", c.sc_emission_limit_interval_s);
  {
    const std::string coupling = t.get<std::string>("sc_coupling", sc_coupling_name(c.sc_coupling));
    if (coupling == "constant")
      c.sc_coupling = ScCoupling::Constant;
    else if (coupling == "linear")
      c.sc_coupling = ScCoupling::Linear;
    else
      t.fail("sc_coupling", "must be \"constant\" or \"linear\", got \"" + coupling + "\"");
  }
  c.phase_scan_points = static_cast<int>(t.get<std::int64_t>("phase_scan_points", c.phase_scan_points));
  c.phase_tolerance_deg = t.get<double>("phase_tolerance_deg", c.phase_tolerance_deg);
  t.finish();
  auto [key, reason] = first_problem(c);
  if (!key.empty()) t.fail(key, reason);
  return c;
}

TrackingConfig TrackingConfig::from_beamline(const fieldmaps::Beamline& beamline) {
  const std::string file = beamline.source_file.empty() ? ("beamline '" + beamline.name + "'") : beamline.source_file;
  if (const toml::node* node = beamline.physics_tables.get("tracking")) {
    const toml::table* tab = node->as_table();
    if (!tab) throw InputError(file + ": [tracking] must be a table");
    ConfigTable t(*beamline.physics_table("tracking"), file, "tracking");  // with line numbers
    return parse(t);
  }
  return TrackingConfig{};
}

}  // namespace photoinj::physics
