// SPDX-License-Identifier: GPL-3.0-or-later
// The [tracking] table: defaults, every key read, unknown keys and bad values rejected with file:line:key.
#include <gtest/gtest.h>

#include "photoinj/common/config.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/tracking_config.hpp"

using namespace photoinj;
using namespace photoinj::physics;

namespace {
TrackingConfig parse(const std::string& text) {
  toml::table t = parse_toml_string(text, "beam.toml");
  ConfigTable c(*t["tracking"].as_table(), "beam.toml", "tracking");
  return TrackingConfig::parse(c);
}
std::string error_of(const std::string& text) {
  try {
    parse(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}
}  // namespace

TEST(TrackingConfig, ReadsEveryKey) {
  auto c = parse(
      "[tracking]\nmethod = \"cvode-adams\"\nerk_table = \"verner-8-5-6\"\nadams_max_order = 5\ngroup_size = 4\n"
      "rtol = 1e-9\natol_position_m = 1e-10\natol_momentum = 1e-9\nmax_step_m = 0.05\ninitial_step_m = 1e-6\n"
      "max_steps = 1000\nmax_time_s = 5e-8\nemission_sigma_t_s = 2e-12\nemission_cut_sigmas = 2.5\n"
      "emission_energy_eV = 0.3\nsc_interval_s = 2e-12\nsc_interval_max_s = 1e-11\nsc_coupling = \"constant\"\n"
      "sc_emission_interval_s = 0.5e-12\nsc_emission_limit_ratio = 0.2\nsc_emission_limit_interval_s = 0.1e-12\n"
      "phase_scan_points = 36\n"
      "phase_tolerance_deg = 1e-3\n");
  EXPECT_EQ(c.method, TrackingConfig::Method::CVODEAdams);
  EXPECT_EQ(c.erk_table_name(), "ARKODE_VERNER_8_5_6");
  EXPECT_EQ(c.adams_max_order, 5);
  EXPECT_EQ(c.group_size, 4);
  EXPECT_DOUBLE_EQ(c.rtol, 1e-9);
  EXPECT_DOUBLE_EQ(c.atol_position_m, 1e-10);
  EXPECT_DOUBLE_EQ(c.atol_momentum, 1e-9);
  EXPECT_DOUBLE_EQ(c.max_step_m, 0.05);
  EXPECT_DOUBLE_EQ(c.initial_step_m, 1e-6);
  EXPECT_EQ(c.max_steps, 1000);
  EXPECT_DOUBLE_EQ(c.max_time_s, 5e-8);
  EXPECT_DOUBLE_EQ(c.emission.sigma_t_s, 2e-12);
  EXPECT_DOUBLE_EQ(c.emission.cut_sigmas, 2.5);
  EXPECT_DOUBLE_EQ(c.emission.kinetic_energy_eV, 0.3);
  EXPECT_DOUBLE_EQ(c.sc_interval_s, 2e-12);
  EXPECT_DOUBLE_EQ(c.sc_interval_max_s, 1e-11);
  EXPECT_EQ(c.sc_coupling, physics::ScCoupling::Constant);
  EXPECT_DOUBLE_EQ(c.sc_emission_interval_s, 0.5e-12);
  EXPECT_DOUBLE_EQ(c.sc_emission_limit_ratio, 0.2);
  EXPECT_DOUBLE_EQ(c.sc_emission_limit_interval_s, 0.1e-12);
  EXPECT_EQ(c.phase_scan_points, 36);
  EXPECT_DOUBLE_EQ(c.phase_tolerance_deg, 1e-3);
}

TEST(TrackingConfig, DefaultsWhenTheBeamlineHasNoTable) {
  auto b = fieldmaps::make_drift_beamline();
  auto c = TrackingConfig::from_beamline(b);
  TrackingConfig d;
  EXPECT_EQ(c.erk_table, d.erk_table);
  EXPECT_EQ(c.erk_table_name(), "ARKODE_DORMAND_PRINCE_7_4_5");
  EXPECT_DOUBLE_EQ(c.rtol, d.rtol);
  EXPECT_DOUBLE_EQ(c.emission.sigma_t_s, 3e-12);
  EXPECT_DOUBLE_EQ(c.emission.kinetic_energy_eV, 0.55);
  EXPECT_EQ(c.sc_coupling, physics::ScCoupling::Linear);
}

TEST(TrackingConfig, RejectsUnknownKeysAndBadValues) {
  auto e = error_of("[tracking]\nrtoll = 1e-8\n");
  EXPECT_NE(e.find("beam.toml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key 'tracking.rtoll'"), std::string::npos) << e;
  e = error_of("[tracking]\nrtol = -1\n");
  EXPECT_NE(e.find("tracking.rtol"), std::string::npos) << e;
  e = error_of("[tracking]\nmethod = \"euler\"\n");
  EXPECT_NE(e.find("tracking.method"), std::string::npos) << e;
  e = error_of("[tracking]\nerk_table = \"rk4\"\n");
  EXPECT_NE(e.find("tracking.erk_table"), std::string::npos) << e;
  e = error_of("[tracking]\nmax_steps = 0\n");
  EXPECT_NE(e.find("tracking.max_steps"), std::string::npos) << e;
  e = error_of("[tracking]\nemission_sigma_t_s = \"3ps\"\n");
  EXPECT_NE(e.find("must be a number"), std::string::npos) << e;
  e = error_of("[tracking]\nsc_interval_s = 1e-11\nsc_interval_max_s = 1e-12\n");
  EXPECT_NE(e.find("sc_interval_max_s"), std::string::npos) << e;
  e = error_of("[tracking]\nsc_coupling = \"quadratic\"\n");
  EXPECT_NE(e.find("tracking.sc_coupling"), std::string::npos) << e;
  EXPECT_NE(e.find("\"constant\" or \"linear\""), std::string::npos) << e;
  e = error_of("[tracking]\nsc_emission_limit_ratio = 1.5\n");
  EXPECT_NE(e.find("tracking.sc_emission_limit_ratio"), std::string::npos) << e;
  // The cap near the space-charge limit is a refinement of the emission's cap, never coarser.
  e = error_of("[tracking]\nsc_emission_interval_s = 0.25e-12\nsc_emission_limit_interval_s = 0.5e-12\n");
  EXPECT_NE(e.find("tracking.sc_emission_limit_interval_s"), std::string::npos) << e;
}

TEST(TrackingConfig, ErrorsThroughABeamlineKeepTheLine) {
  // The beamline keeps the file's own [tracking] node (toml++ copies drop source positions), so an error names
  // file:line even after the Beamline was copied; a table changed since falls back to the copy's values.
  const std::string text = "name = \"d\"\nz_end_m = 1.0\n\n[tracking]\nrtol = 1e-6\nrtoll = 3\n";
  const fieldmaps::Beamline original = fieldmaps::parse_beamline_toml(text, "bl.toml");
  const fieldmaps::Beamline copy = original;  // NOLINT(performance-unnecessary-copy-initialization): the point
  try {
    TrackingConfig::from_beamline(copy);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(":6:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("tracking.rtoll"), std::string::npos) << e.what();
  }
  fieldmaps::Beamline changed = original;
  changed.physics_tables.insert_or_assign("tracking", toml::table{{"rtol", 1e-7}});
  EXPECT_DOUBLE_EQ(TrackingConfig::from_beamline(changed).rtol, 1e-7);
}
