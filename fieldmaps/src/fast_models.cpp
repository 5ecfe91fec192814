// SPDX-License-Identifier: GPL-3.0-or-later
// The embedded FAST field models: the project's own fitted representations of the public FAST maps, so that the
// built-in `fast` beamline needs no external file. Every number below comes from
// fieldmaps/scripts/fit_fast_models.py run on ../shared/fast-reference/ (NIUaard/FAST start-to-end set, P. Piot);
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
    1.798755124845e-01, -3.252276990423e-01, -8.195550824332e-01, -2.419148245906e-01,
    7.436175834671e-02, 2.563932152937e-02, 8.690596885767e-02, 5.999211747943e-02,
    -1.186531059758e-02, -1.065454673285e-02, -1.172408671275e-02, -1.221262811035e-02,
    1.296528099199e-05, 3.333291176738e-03, 1.929001218296e-03, 1.808903470097e-03,
    5.842127062683e-04, -7.379783444938e-04, -4.194460953250e-04, -1.504511188854e-04,
    -2.034871544929e-04, 1.250571466423e-04, 9.015586162818e-05, -1.261914262435e-05,
    4.787295471963e-05, -2.023889718869e-05, -1.172051475813e-05, 8.111564755560e-06,
    -9.531799044333e-06, 5.401208667517e-06,
};

// ---- TESLA 9-cell: Fourier series on [-L, L], period 2L, L = 0.71778 m (the range of tesla_SF2013.dat) --------
// e(z) = sum_n kTeslaCos[n] cos(n pi z / L) + sum_{n>=1} kTeslaSin[n-1] sin(n pi z / L). Least-squares fit to the
// map normalized to max |Ez| = 1, constrained to e(+-L) = 0, rescaled to max |e| = 1. Fit quality against the map:
// tesla: rms 0.2211% of peak, max 0.5760%
constexpr double kTeslaHalfLength_m = 0.71778;
constexpr double kTeslaCos[40] = {
    7.569755431783e-02, -9.655642332927e-02, -2.516703709888e-02, 1.572106192071e-01,
    -1.979929776209e-01, 1.259594559268e-01, 7.396193318262e-01, 3.663404000900e-01,
    -8.595352307899e-02, -3.467986591382e-03, 2.817648350364e-02, -1.844879932739e-02,
    2.069174768811e-03, 3.072905794024e-03, -1.265379359963e-03, -4.565736763257e-03,
    1.834461420338e-03, 6.038490354698e-03, -3.050391953246e-02, -4.087285456575e-02,
    -5.108245822920e-03, 5.209351472244e-03, -3.445676729638e-03, -5.575264317914e-04,
    7.145710553195e-04, -1.043182092148e-03, -5.660465251360e-04, 3.427179287888e-05,
    -1.244694312954e-04, -1.207444012104e-03, 7.481547221568e-04, 3.981601001919e-03,
    2.022602371128e-03, -8.158505204418e-04, -3.060959205171e-04, 7.541519933260e-05,
    -3.555735243753e-04, -2.011482337577e-04, -9.984965353652e-05, -1.920229146423e-04,
};
constexpr double kTeslaSin[39] = {
    2.542458181917e-03, -2.540015600065e-03, 6.188446239364e-06, 2.489422269189e-03,
    -2.622535245634e-03, -3.779296302293e-03, -1.927314033128e-03, -5.631989465517e-04,
    6.970951273529e-04, -1.721624402911e-04, -2.886707178742e-04, 4.170007029817e-04,
    -2.635527075241e-04, -2.949723979463e-05, 3.212964407312e-04, -3.354968506015e-04,
    2.020211626672e-05, 6.784540638959e-04, 5.545285526345e-04, 2.546843677579e-04,
    -7.813225817955e-05, -6.872456360657e-05, 1.147731118698e-04, -3.055237962011e-05,
    -3.156709717897e-05, 6.984864307468e-05, -3.528881982238e-05, -3.526208832868e-06,
    6.050223479810e-05, -6.010586602151e-05, -1.151237229028e-04, -5.984411091400e-05,
    -1.264175216913e-06, 2.433369380995e-05, -2.949179726856e-06, -4.532217554019e-06,
    1.604585408203e-05, -4.334765994631e-07, -2.379149796227e-07,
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
  // Knot spacing 0.4 mm: the shortest wavelength of the series is 2L/39 = 37 mm.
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
  s.bucking = ThickCoil{0.05260377915438156, 0.17317624901268047, 0.12273786176246441, -0.07093052278162636, 303.2, 0.0};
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
