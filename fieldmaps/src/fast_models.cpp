// SPDX-License-Identifier: GPL-3.0-or-later
// The embedded FAST field models: the project's own fitted representations of the public FAST maps, so that the
// built-in `fast` beamline needs no external file. Every number below comes from
// fieldmaps/scripts/fit_fast_models.py run on the public maps of the NIUaard/FAST start-to-end set (P. Piot);
// the maps themselves are not part of this repository. docs/physics.md, "Field models", describes each fit.
#include "photoinj/fieldmaps/fast_models.hpp"

#include <cmath>
#include <iterator>

#include "photoinj/common/error.hpp"
#include "photoinj/common/units.hpp"

namespace photoinj::fieldmaps {

namespace {

// ---- Gun: cosine series on [0, L], L = 0.265 m (the range of rfgun_SF2013.dat, SUPERFISH 2013) ---------------
// e(z) = sum_n kGunCos[n] cos(n pi z / L). Least-squares fit to the map normalized to max |Ez| = 1, rescaled so
// that e(0) = -1 exactly (the map's largest |Ez| is on the cathode and negative in the SUPERFISH sign, which is
// kept: with phase 0 at t = 0, Ez(cathode) < 0 accelerates electrons). Fit quality against the map:
// gun: rms 0.0004% of peak, max 0.0013%
constexpr double kGunLength_m = 0.265;
constexpr double kGunCos[30] = {
    1.798755124845e-01,  -3.252276990423e-01, -8.195550824332e-01, -2.419148245906e-01, 7.436175834671e-02,
    2.563932152937e-02,  8.690596885767e-02,  5.999211747943e-02,  -1.186531059758e-02, -1.065454673285e-02,
    -1.172408671275e-02, -1.221262811035e-02, 1.296528099199e-05,  3.333291176738e-03,  1.929001218296e-03,
    1.808903470097e-03,  5.842127062683e-04,  -7.379783444938e-04, -4.194460953250e-04, -1.504511188854e-04,
    -2.034871544929e-04, 1.250571466423e-04,  9.015586162818e-05,  -1.261914262435e-05, 4.787295471963e-05,
    -2.023889718869e-05, -1.172051475813e-05, 8.111564755560e-06,  -9.531799044333e-06, 5.401208667517e-06,
};

// ---- TESLA 9-cell: Fourier series on [-L, L], period 2L, L = 0.71778 m (the range of tesla_SF2013.dat) --------
// e(z) = sum_n kTeslaCos[n] cos(n pi z / L) + sum_{n>=1} kTeslaSin[n-1] sin(n pi z / L). Least-squares fit to the
// map normalized to max |Ez| = 1, constrained to e(+-L) = 0, rescaled to max |e| = 1. Fit quality against the map:
// tesla: rms 0.0534% of peak, max 0.1506%
constexpr double kTeslaHalfLength_m = 0.71778;
constexpr double kTeslaCos[60] = {
    7.589193313446e-02,  -9.680527966233e-02, -2.522871482504e-02, 1.576091586795e-01,  -1.984955582177e-01,
    1.262782688445e-01,  7.415087329858e-01,  3.672724598175e-01,  -8.617027532325e-02, -3.479361442997e-03,
    2.825089329890e-02,  -1.849839180306e-02, 2.076980620554e-03,  3.078217934721e-03,  -1.266080009299e-03,
    -4.579911876043e-03, 1.841668304661e-03,  6.051367759581e-03,  -3.057921215960e-02, -4.097965413722e-02,
    -5.118750521638e-03, 5.220113431090e-03,  -3.451940654169e-03, -5.614762276932e-04, 7.189216856838e-04,
    -1.048371455531e-03, -5.649648177262e-04, 3.183202829754e-05,  -1.222594184887e-04, -1.213052695957e-03,
    7.525896740135e-04,  3.989229623708e-03,  2.030287490008e-03,  -8.204596301763e-04, -3.043491451962e-04,
    7.307978053257e-05,  -3.539542395888e-04, -2.041890987772e-04, -9.757689289553e-05, -1.950392082724e-04,
    -2.115686138638e-04, -9.081556877634e-05, -1.027857981714e-04, -4.623250731631e-04, -5.335323313325e-04,
    -1.647603850940e-04, -4.817857479620e-05, -1.386171011483e-04, -1.047395656925e-04, -7.615672777990e-05,
    -9.824431959084e-05, -8.624413035541e-05, -7.087760516094e-05, -7.339311602212e-05, -8.032532014706e-05,
    -4.894988906797e-05, -1.253761488781e-05, -3.179729390728e-05, -6.178122012294e-05, -5.168185013980e-05,
};
constexpr double kTeslaSin[59] = {
    2.548944336698e-03,  -2.546495308608e-03, 6.204079693651e-06,  2.495773479895e-03,  -2.629225413799e-03,
    -3.788938151283e-03, -1.932231062376e-03, -5.646352379039e-04, 6.988735808254e-04,  -1.726017817434e-04,
    -2.894069261315e-04, 4.180647338170e-04,  -2.642252555013e-04, -2.957233822302e-05, 3.221162269147e-04,
    -3.363527675175e-04, 2.025344550837e-05,  6.801847924834e-04,  5.559431411079e-04,  2.553341776629e-04,
    -7.833160202780e-05, -6.890033044532e-05, 1.150649419241e-04,  -3.063037978466e-05, -3.164688907778e-05,
    7.002615532183e-05,  -3.538048399796e-05, -3.534820776068e-06, 6.065678499058e-05,  -6.026105233135e-05,
    -1.154194318814e-04, -5.999800811209e-05, -1.268436927353e-06, 2.439493882304e-05,  -2.956264765877e-06,
    -4.543648097671e-06, 1.608633548102e-05,  -4.351119620395e-07, -2.380311405960e-07, 1.188940353347e-05,
    -2.047319009783e-06, 1.775654767254e-06,  2.082523654695e-05,  1.867236399716e-05,  7.204036357561e-06,
    9.573262013289e-07,  2.091819385941e-06,  4.912118416267e-06,  2.120374659765e-06,  1.766877639630e-06,
    3.863588888961e-06,  1.897968802340e-06,  1.945862313633e-06,  3.380962420516e-06,  8.912889528227e-07,
    -7.478522124458e-07, 6.857589974349e-07,  1.963477644879e-06,  2.065315659710e-06,
};

AxisDerivs cos_series(const double* a, int n, double kz, double z) {
  AxisDerivs d;
  for (int i = 0; i < n; ++i) {
    const double k = kz * i, c = std::cos(k * z), s = std::sin(k * z);
    d.f += a[i] * c;
    d.d1 -= a[i] * k * s;
    d.d2 -= a[i] * k * k * c;
    d.d3 += a[i] * k * k * k * s;
  }
  return d;
}
AxisDerivs sin_series(const double* b, int n, double kz, double z) {  // b[0] multiplies sin(1 kz z)
  AxisDerivs d;
  for (int i = 1; i <= n; ++i) {
    const double k = kz * i, c = std::cos(k * z), s = std::sin(k * z), bi = b[i - 1];
    d.f += bi * s;
    d.d1 += bi * k * c;
    d.d2 -= bi * k * k * s;
    d.d3 -= bi * k * k * k * c;
  }
  return d;
}

}  // namespace

AxisDerivs fast_gun_model(double z_m) {
  if (z_m < 0.0 || z_m > kGunLength_m) return {};
  return cos_series(kGunCos, static_cast<int>(std::size(kGunCos)), constants::pi / kGunLength_m, z_m);
}

AxisDerivs tesla_9cell_model(double z_m) {
  if (std::abs(z_m) > kTeslaHalfLength_m) return {};
  const double kz = constants::pi / kTeslaHalfLength_m;
  AxisDerivs a = cos_series(kTeslaCos, static_cast<int>(std::size(kTeslaCos)), kz, z_m);
  const AxisDerivs b = sin_series(kTeslaSin, static_cast<int>(std::size(kTeslaSin)), kz, z_m);
  a.f += b.f;
  a.d1 += b.d1;
  a.d2 += b.d2;
  a.d3 += b.d3;
  return a;
}

const AxisProfile& fast_gun_profile() {
  // Knot spacing 0.2 mm: the shortest wavelength of the series is 2L/29 = 18 mm, so the spline's relative error,
  // of order (k h)^6, is below 1e-9 on e and (k h)^3 ~ 3e-4 on the small e''' term.
  static const AxisProfile p = AxisProfile::from_function(fast_gun_model, 0.0, kGunLength_m, 0.2e-3);
  return p;
}

const AxisProfile& tesla_9cell_profile() {
  // Knot spacing 0.4 mm: the shortest wavelength of the series is 2L/59 = 24 mm, so (k h)^6 ~ 1e-9.
  static const AxisProfile p =
      AxisProfile::from_function(tesla_9cell_model, -kTeslaHalfLength_m, kTeslaHalfLength_m, 0.4e-3);
  return p;
}

BuckedSolenoid fast_bucked_solenoid() {
  // Effective air-core coils fitted to fastbothsol_main100A.dat (POISSON, main coil at 100 A with the bucking
  // coil set for Bz(0) = 0), starting from the windings of astasolasblt.am (r 14.30..25.22 cm, length 6.24 cm,
  // centres 17.57 cm and -6.77 cm). The iron yoke (r 14.00..28.85 cm around each coil, pole gap at r = 14 cm)
  // concentrates the field, so the effective coils differ from the windings; the main coil's radial thickness
  // sits at the fit's lower bound of 1 cm. Fit quality of the normalized pair against the map:
  // solenoid pair: rms 0.1844% of peak, max 0.5168%
  // ThickCoil{r_inner_m, r_outer_m, length_m, z_center_m, turns, current_A}. The currents are effective (they
  // give 0.18 T in the air-core model) and are derived by update_currents(); the turns are those of the POISSON
  // model (cur = 30320 A-turns at 100 A: 303.2 turns), kept for the record.
  BuckedSolenoid s;
  s.name = "solenoid";
  s.main = ThickCoil{0.09784713262262125, 0.10784713262262142, 0.11775121746824156, 0.1748303583813336, 303.2, 0.0};
  s.bucking =
      ThickCoil{0.05260377915438156, 0.17317624901268047, 0.12273786176246441, -0.07093052278162636, 303.2, 0.0};
  // Nominal peak 0.18 T (1.8 kG), the seed paper's nominal solenoid setting; the ASTRA deck round_1nC.in has
  // MaxB = 0.17766 T, i.e. solenoid strength 0.987 in these units.
  s.peak_T = 0.18;
  s.scale = 1.0;
  s.z_cathode_m = 0.0;
  // The reference map's range; beyond it ASTRA, too, takes the field as zero.
  s.z_begin_m = -0.5;
  s.z_end_m = 1.5;
  s.update_currents();
  return s;
}

AxisProfile embedded_profile(const std::string& model) {
  if (model == "fast_gun") return fast_gun_profile();
  if (model == "tesla_9cell") return tesla_9cell_profile();
  if (model == "fast_bucked_solenoid_axis") return fast_bucked_solenoid().shape;
  throw InputError("unknown on-axis model '" + model + "' (known: fast_gun, tesla_9cell, fast_bucked_solenoid_axis)");
}

}  // namespace photoinj::fieldmaps
