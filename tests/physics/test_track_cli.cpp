// SPDX-License-Identifier: GPL-3.0-or-later
// `photoinj track` end to end: bad input is a clear error with a non-zero exit, the same seed gives the same --json
// with 1 and 2 threads, --dump files have the openPMD-beamphysics layout (read back with h5py), and --beam of a dump
// reproduces the run downstream.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "test_support.hpp"

using photoinj::testing::run;
using photoinj::testing::temp_dir;
using Json = nlohmann::json;

namespace {

using photoinj::testing::exe;

Json track_json(const std::string& args) {
  auto r = run(exe() + " " + args + " --json", false);
  EXPECT_EQ(r.status, 0) << args << "\n" << r.output;
  Json j = Json::parse(r.output, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << r.output;
  return j;
}

const Json& screen(const Json& j, const std::string& name) {
  for (const auto& s : j["screens"])
    if (s["name"] == name) return s;
  static const Json none;
  ADD_FAILURE() << "no screen " << name;
  return none;
}

bool have_h5py() { return run("/usr/bin/python3 -c 'import h5py, numpy'").status == 0; }

}  // namespace

TEST(TrackCli, BadInputIsAClearError) {
  auto dir = temp_dir("track_bad");
  // An image with no signal (all zero), as ASCII PGM; a text file posing as a beam; an HDF5 file without openPMD.
  std::ofstream(dir / "dark.pgm") << "P2\n4 4\n255\n0 0 0 0\n0 0 0 0\n0 0 0 0\n0 0 0 0\n";
  std::ofstream(dir / "beam.h5") << "this is not HDF5\n";
  const std::string base = exe() + " track --space-charge off --particles 20 ";
  ASSERT_EQ(run(base + "--screens gun_exit --dump " + (dir / "d").string()).status, 0);
  std::filesystem::copy_file(dir / "d" / "gun_exit.h5", dir / "bare.h5");
  if (have_h5py()) {
    ASSERT_EQ(run("/usr/bin/python3 -c \"import h5py; f = h5py.File('" + (dir / "bare.h5").string() +
                  "', 'r+'); del f.attrs['basePath']\"")
                  .status,
              0);
  }
  const std::vector<std::pair<std::string, std::string>> cases{
      {"--phase nan", "--phase"},
      {"--phase inf", "--phase"},
      {"--phase -inf", "--phase"},
      {"--phase 180.5", "outside [-180, 180]"},
      {"--phase -200", "outside [-180, 180]"},
      {"--solenoid 0", "--solenoid"},
      {"--solenoid -0.5", "--solenoid"},
      {"--solenoid nan", "--solenoid"},
      {"--energy-window 1", "--energy-window"},
      {"--energy-window -0.1", "--energy-window"},
      {"--energy-window nan", "--energy-window"},
      {"--charge nan", "--charge"},
      {"--charge 0", "--charge"},
      {"--laser image:" + (dir / "dark.pgm").string(), "no signal"},
      {"--laser donut:r=1mm", "unknown kind 'donut'"},
      {"--laser tophat:r=0", "r must be positive"},
      {"--screens nosuch", "no screen 'nosuch'"},
      {"--screens back@-0.1", "not downstream of the cathode"},
      {"--screens zero@0", "not downstream of the cathode"},
      {"--screens far@100", "beyond the end"},
      {"--beam " + (dir / "beam.h5").string(), "not a readable HDF5 file"},
      {"--beam " + (dir / "missing.h5").string(), "no such particle file"},
      {"--beamline " + (dir / "nosuch.toml").string(), "nosuch.toml"},
  };
  for (const auto& [args, needle] : cases) {
    auto r = run(base + args);
    EXPECT_NE(r.status, 0) << args << "\n" << r.output;
    EXPECT_NE(r.output.find(needle), std::string::npos) << args << "\n" << r.output;
  }
  if (have_h5py()) {
    auto r = run(base + "--beam " + (dir / "bare.h5").string());
    EXPECT_NE(r.status, 0);
    EXPECT_NE(r.output.find("basePath"), std::string::npos) << r.output;
  }
  // Zero particles and non-numbers are refused too (by the option parser or by the settings check).
  for (const std::string args : {"--particles 0", "--particles -3", "--space-charge maybe", "--phase abc"}) {
    auto r = run(exe() + " track --space-charge off " + args);
    EXPECT_NE(r.status, 0) << args << "\n" << r.output;
  }
  std::filesystem::remove_all(dir);
}

// Determinism: the seed fixes the emission, the per-particle (grouped) integration does not depend on which thread
// runs it, and every reduction runs in particle order. Reference: the run with 1 thread. Tolerance: identical JSON
// (wall time removed).
TEST(TrackCli, SameSeedSameJsonWithOneAndTwoThreads) {
  for (const std::string sc : {"off", "on"}) {
    const std::string args =
        " track --particles 300 --seed 7 --space-charge " + sc + (sc == "on" ? " --screens end@0.03" : "");
    Json a = track_json("--threads 1" + args), b = track_json("--threads 2" + args);
    a.erase("wall_s");
    b.erase("wall_s");
    EXPECT_EQ(a.dump(), b.dump()) << "space charge " << sc;
    EXPECT_GT(a["screens"][0]["n_particles"].get<double>(), 0);
  }
}

// The dump's layout as openPMD-beamphysics' ParticleGroup reads it (pmd_beamphysics/readers.py): root attributes as
// fixed-length strings, /data/<i>/particles/electron/{position,momentum}/{x,y,z}, time, weight, particleStatus, each
// with unitSI and a 7-element unitDimension, momenta in eV/c (unitSI = e/c). Reference: the run's own --json (the
// file's live particles give the same count, charge and mean kinetic energy). Tolerance: rounding (1e-9 relative).
TEST(TrackCli, DumpHasTheOpenPmdBeamphysicsLayout) {
  if (!have_h5py()) GTEST_SKIP() << "/usr/bin/python3 with h5py and numpy not available";
  auto dir = temp_dir("track_dump");
  Json j =
      track_json("track --particles 300 --space-charge off --screens gun_exit,cc1_exit --dump " + (dir / "d").string());
  for (const std::string name : {"gun_exit", "cc1_exit"}) {
    const Json& s = screen(j, name);
    const std::string file = (dir / "d" / (name + ".h5")).string();
    ASSERT_TRUE(std::filesystem::exists(file)) << file;
    std::ofstream py(dir / "check.py");
    py << "import h5py, numpy as np, sys\n"
          "f = h5py.File(sys.argv[1], 'r')\n"
          "for k, v in [('openPMD', b'2.0.0'), ('openPMDextension', b'BeamPhysics;SpeciesType'),\n"
          "             ('basePath', b'/data/%T/'), ('particlesPath', b'particles/')]:\n"
          "    a = f.attrs[k]\n"
          "    assert isinstance(a, bytes) or a.dtype.kind == 'S', (k, type(a))\n"
          "    assert bytes(a) == v, (k, a)\n"
          "its = list(f['data'])\n"
          "assert len(its) == 1, its\n"
          "g = f['data/' + its[0] + '/particles/electron']\n"
          "assert bytes(g.attrs['speciesType']) == b'electron'\n"
          "recs = ['position/x', 'position/y', 'position/z', 'momentum/x', 'momentum/y', 'momentum/z', 'time',\n"
          "        'weight', 'particleStatus']\n"
          "for r in recs:\n"
          "    d = g[r]\n"
          "    assert 'unitSI' in d.attrs and 'unitDimension' in d.attrs, r\n"
          "    assert len(d.attrs['unitDimension']) == 7, r\n"
          "    assert d.shape == (int(g.attrs['numParticles']),), r\n"
          "assert abs(g['momentum/z'].attrs['unitSI'] - 1.602176634e-19 / 299792458.0) < 1e-40\n"
          "assert list(g['momentum'].attrs['unitDimension']) == [1, 1, -1, 0, 0, 0, 0]\n"
          "assert list(g['weight'].attrs['unitDimension']) == [0, 0, 1, 1, 0, 0, 0]\n"
          "st = g['particleStatus'][:]\n"
          "live = st == 1\n"
          "px, py, pz = (g['momentum/' + c][:][live] for c in 'xyz')\n"
          "m = 510998.95\n"
          "ek = np.sqrt(px**2 + py**2 + pz**2 + m**2) - m\n"
          "w = g['weight'][:][live]\n"
          "z = g['position/z'][:][live]\n"
          "assert np.all(np.abs(z - float(sys.argv[2])) < 1e-12), 'live particles not on the screen plane'\n"
          "print(int(live.sum()), repr(float(w.sum())), repr(float((w * ek).sum() / w.sum() * 1e-6)))\n";
    py.close();
    auto r = run(
        "/usr/bin/python3 " + (dir / "check.py").string() + " " + file + " " + std::to_string(s["z_m"].get<double>()),
        false);
    ASSERT_EQ(r.status, 0) << r.output;
    std::istringstream is(r.output);
    double n = 0, q = 0, e = 0;
    is >> n >> q >> e;
    EXPECT_EQ(n, s["n_particles"].get<double>()) << name;
    EXPECT_NEAR(q, s["charge_C"].get<double>(), 1e-9 * q) << name;
    EXPECT_NEAR(e, s["energy_MeV"].get<double>(), 1e-9 * e) << name;
  }
  std::filesystem::remove_all(dir);
}

// --beam of the gun_exit dump, tracked on to cc2_exit, reproduces the full run there. Reference: the full run from the
// cathode. Tolerance: 1e-4 relative on every parameter: the restart at the plane changes the integrator's step
// sequence, so the two runs differ at the integration-error level (~1e-5, docs/perf/tracker.md).
TEST(TrackCli, BeamFileOfADumpReproducesTheRunDownstream) {
  auto dir = temp_dir("track_beam");
  const std::string common = " --particles 300 --space-charge off --seed 3";
  Json full = track_json("track" + common + " --screens gun_exit,cc2_exit --dump " + (dir / "d").string());
  Json part = track_json("track" + common + " --screens cc2_exit --beam " + (dir / "d" / "gun_exit.h5").string());
  const Json &a = screen(full, "cc2_exit"), &b = screen(part, "cc2_exit");
  EXPECT_EQ(a["n_particles"], b["n_particles"]);
  for (const auto& key : {"emit_nx_m", "emit_ny_m", "alpha_x", "alpha_y", "beta_x_m", "beta_y_m", "energy_MeV",
                          "sigma_x_m", "sigma_y_m", "sigma_t_s", "charge_C"}) {
    const double x = a[key].get<double>(), y = b[key].get<double>();
    EXPECT_NEAR(y, x, 1e-4 * std::abs(x)) << key;
  }
  EXPECT_EQ(full["reference"]["crest_phase_deg"], part["reference"]["crest_phase_deg"]);
  std::filesystem::remove_all(dir);
}
