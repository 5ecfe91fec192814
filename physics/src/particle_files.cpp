// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/physics/particle_files.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "photoinj/common/error.hpp"
#include "photoinj/common/numbers.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/common/units.hpp"

namespace photoinj::physics {

namespace {

constexpr int kAstraElectron = 1;
constexpr int kAstraStandard = 5, kAstraProbe = 3, kAstraCathode = -1, kAstraProbeAtCathode = -3;
constexpr double kNs = 1e-9;  ///< s per ns (ASTRA's clock)
constexpr double kNc = 1e-9;  ///< C per nC (ASTRA's macro-charge)

/// An integer column (species, flag), written by ASTRA as an integer and by some tools as a float ("5.0").
bool parse_integer(const std::string& tok, int& out) {
  double v = 0.0;
  if (!parse_finite_number(tok, v) || v != std::floor(v) || std::abs(v) > 1e6) return false;
  out = static_cast<int>(v);
  return true;
}

struct AstraLine {
  double x, y, z, px, py, pz, clock_ns, q_nC;
  int species, flag;
  std::size_t lineno;
};

bool is_hdf5(const std::string& path) {
  static const unsigned char sig[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  std::ifstream in(path, std::ios::binary);
  unsigned char buf[8] = {0};
  return in.read(reinterpret_cast<char*>(buf), 8) && std::memcmp(buf, sig, 8) == 0;
}

}  // namespace

ParticleFormat parse_particle_format(const std::string& name, const std::string& flag) {
  if (name == "openpmd") return ParticleFormat::OpenPMD;
  if (name == "astra") return ParticleFormat::Astra;
  throw InputError(flag + ": unknown particle file format '" + name + "' (known: openpmd, astra)");
}

const char* particle_file_extension(ParticleFormat f) { return f == ParticleFormat::Astra ? ".astra" : ".h5"; }

Bunch read_astra_particles(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open the ASTRA particle file");
  std::vector<AstraLine> rows;
  std::string line;
  std::size_t lineno = 0;
  static const char* kColumns = "x y z px py pz clock charge species flag";
  while (std::getline(in, line)) {
    ++lineno;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#' || line[first] == '!') continue;
    const std::string where = path + ":" + std::to_string(lineno);
    std::istringstream ls(line);
    std::vector<std::string> tok;
    for (std::string t; ls >> t;) tok.push_back(t);
    if (tok.size() != 10)
      throw InputError(where + ": expected the ten columns of an ASTRA particle (" + kColumns + "), found " +
                       std::to_string(tok.size()));
    AstraLine r{};
    double* num[8] = {&r.x, &r.y, &r.z, &r.px, &r.py, &r.pz, &r.clock_ns, &r.q_nC};
    static const char* names[8] = {"x", "y", "z", "px", "py", "pz", "clock", "charge"};
    for (int c = 0; c < 8; ++c)
      if (!parse_finite_number(tok[c], *num[c]))
        throw InputError(where + ": column " + std::to_string(c + 1) + " (" + names[c] + ") '" + tok[c] +
                         "' is not a finite number");
    if (!parse_integer(tok[8], r.species))
      throw InputError(where + ": column 9 (species index) '" + tok[8] + "' is not an integer");
    if (!parse_integer(tok[9], r.flag))
      throw InputError(where + ": column 10 (status flag) '" + tok[9] + "' is not an integer");
    if (r.species != kAstraElectron)
      throw InputError(where + ": species index " + std::to_string(r.species) +
                       " is not supported (electrons, index 1, only)");
    r.lineno = lineno;
    rows.push_back(r);
  }
  if (rows.empty()) throw InputError(path + ": the ASTRA particle file has no particle lines");
  const AstraLine& ref = rows.front();
  const double mc_eV = constants::m_e_c2_eV;  // u = p c / (m c^2), p in eV/c
  Bunch b;
  b.reserve(rows.size());
  std::size_t n_alive = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const AstraLine& r = rows[i];
    if (i == 0 && r.q_nC == 0.0) continue;  // a reference line without charge is not a particle
    Particle p;
    p.x = r.x;
    p.y = r.y;
    p.ux = r.px / mc_eV;
    p.uy = r.py / mc_eV;
    if (i == 0) {
      p.z = r.z;
      p.uz = r.pz / mc_eV;
      p.t = r.clock_ns * kNs;
    } else {
      p.z = ref.z + r.z;
      p.uz = (ref.pz + r.pz) / mc_eV;
      p.t = (ref.clock_ns + r.clock_ns) * kNs;
    }
    p.weight_C = std::abs(r.q_nC) * kNc;
    const bool live =
        r.flag == kAstraStandard || r.flag == kAstraProbe || r.flag == kAstraCathode || r.flag == kAstraProbeAtCathode;
    if (live) {
      ++n_alive;
    } else {
      p.status = Status::LostAperture;
      p.lost_z_m = p.z;
      p.lost_t_s = p.t;
    }
    p.cathode_armed = p.z >= 0.0;
    b.push_back(p);
  }
  if (n_alive == 0)
    throw InputError(path + ": no live particle (ASTRA flag 5, 3, -1 or -3) among " + std::to_string(b.size()));
  return b;
}

void write_astra_particles(const std::string& path, const Bunch& particles) {
  double q = 0.0, z = 0.0, pz = 0.0, t = 0.0;
  for (const Particle& p : particles)
    if (p.alive()) {
      q += p.weight_C;
      z += p.weight_C * p.z;
      pz += p.weight_C * p.uz;
      t += p.weight_C * p.t;
    }
  if (!(q > 0.0)) throw InputError(path + ": no live particle with charge to write as an ASTRA distribution");
  const double mc_eV = constants::m_e_c2_eV;
  const double z_ref = z / q, pz_ref_eV = pz / q * mc_eV, t_ref_ns = t / q / kNs;
  std::string text;
  char buf[512];
  auto row = [&](double x, double y, double zz, double px, double py, double ppz, double clock, double charge) {
    const int n = std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %d %d\n", x, y, zz,
                                px, py, ppz, clock, charge, kAstraElectron, kAstraStandard);
    text.append(buf, static_cast<std::size_t>(n));
  };
  row(0.0, 0.0, z_ref, 0.0, 0.0, pz_ref_eV, t_ref_ns, 0.0);
  for (const Particle& p : particles)
    if (p.alive())
      row(p.x, p.y, p.z - z_ref, p.ux * mc_eV, p.uy * mc_eV, p.uz * mc_eV - pz_ref_eV, p.t / kNs - t_ref_ns,
          -p.weight_C / kNc);
  write_text_atomically(path, text);
}

Bunch read_particle_file(const std::string& path, ParticleFileInfo* info) {
  std::ifstream probe(path);
  if (!probe) throw InputError(path + ": no such particle file (or it cannot be read)");
  // A file named .h5/.hdf5 is meant as HDF5: a damaged one gets the HDF5 reader's error, not an ASTRA one.
  const std::string ext = std::filesystem::path(path).extension().string();
  if (is_hdf5(path) || ext == ".h5" || ext == ".hdf5") return read_openpmd(path, info);
  if (info) *info = ParticleFileInfo{};
  return read_astra_particles(path);
}

void write_particle_file(const std::string& path, const Bunch& particles, const ParticleFileInfo& info,
                         ParticleFormat format) {
  if (format == ParticleFormat::Astra)
    write_astra_particles(path, particles);
  else
    write_openpmd(path, particles, info);
}

}  // namespace photoinj::physics
