#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Measured-like laser spots: the `shaped:` laser spec and the seeded family that draws them from stated ranges.
//
// A real virtual-cathode frame is not a top-hat: its edge has a finite slope (a super-Gaussian of some order), the
// spot is elliptical and rotated, off the axis, has hot spots, diffraction rings from the apertures of the laser
// transport, speckle, an intensity gradient across it, a low halo around it, and an aperture may clip it. Each is
// a term of the intensity below, in the cathode's coordinates (m), every length in SI:
//   rho^2 = (x'/a)^2 + (y'/b)^2,  (x', y') = R(-angle) (x - dx, y - dy),  a = r sqrt(e), b = r / sqrt(e)
//   I = exp(-ln 2 rho^(2 order))                                   flat top with I = 1/2 at rho = 1 (r: half-intensity
//   radius)
//       * (1 + rings cos(2 pi rho r / ring_period))                  concentric diffraction rings
//       * max(0, 1 + gradient ((x - dx) cos g + (y - dy) sin g) / r) a linear gradient across the spot, direction g
//       * max(0, 1 + speckle z(x, y))                                z: a unit-variance Gaussian random field, grain
//       + sum_k hotspot_amp exp(-|x - x_k|^2 / (2 hotspot_size^2))   hot spots at seeded places inside the spot
//       + halo exp(-|x - d|^2 / (2 halo_width^2))                    a wide low pedestal
//   and I = 0 outside the aperture |x| > clip (on the axis).
// The intensity is rasterized on a square grid of `pixel` (default 10 um) and is then an image density
// (laser.hpp): sampled and rendered exactly as a camera frame.

#include <array>
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace photoinj::physics {

/// The parameters of one `shaped:` spot. Lengths in m, angles in rad; the amplitudes are relative to the flat top.
struct ShapedLaser {
  double radius_m = 1.2e-3;       ///< r, the half-intensity radius of the flat top (geometric mean of the axes)
  double order = 8.0;             ///< super-Gaussian order (1: a Gaussian; large: a hard edge)
  double ellipticity = 1.0;       ///< e = a / b, the axes' ratio (area kept)
  double angle_rad = 0.0;         ///< the major axis from +x, counter-clockwise
  double dx_m = 0.0, dy_m = 0.0;  ///< centroid offset from the axis
  int hotspots = 0;
  double hotspot_size_m = 0.1e-3;  ///< rms width of each hot spot
  double hotspot_amp = 0.3;        ///< peak of each hot spot, of the flat top
  double rings = 0.0;              ///< modulation depth of the rings, in [0, 1)
  double ring_period_m = 0.3e-3;
  double speckle = 0.0;    ///< contrast (rms of the multiplicative field), in [0, 1]
  double grain_m = 40e-6;  ///< correlation length of the speckle (rms of its Gaussian kernel)
  double gradient = 0.0;   ///< relative slope across one radius, in [0, 1]
  double gradient_angle_rad = 0.0;
  double halo = 0.0;             ///< peak of the halo, of the flat top
  double halo_width_m = 1.5e-3;  ///< rms width of the halo
  double clip_m = 0.0;           ///< aperture radius on the axis; 0: no aperture
  std::uint64_t seed = 1;        ///< the hot spots' places and the speckle field
  double pixel_m = 10e-6;        ///< raster pixel

  /// The canonical spec text, `shaped:r=...,order=...,...` with every parameter that differs from its default
  /// (lengths in um and numbers with 9 significant digits, angles in deg): parsing it gives this spot back to
  /// those digits, and the same seed.
  std::string spec() const;
};

/// Parses the options of a `shaped:` spec (after the colon, as key=value pairs); InputError naming the spec, the key
/// and the reason for an unknown key, a missing unit, a value out of its range.
ShapedLaser parse_shaped(const std::map<std::string, std::string>& options, const std::string& spec);
/// The option keys `shaped:` takes.
const std::vector<std::string>& shaped_keys();

/// The intensity on the raster: `width` x `height` pixels of `pixel_m`, row-major, row 0 at +y, centred on the
/// axis (the layout of an image density). Deterministic for the parameters (the seed included).
std::vector<double> rasterize(const ShapedLaser& s, int& width, int& height);

/// A seeded family of measured-like spots (the scan file's [laser_family] table; docs/formats.md): `count` members,
/// member k's parameters drawn uniformly from each [min, max] range with a stream of its own (the family seed and
/// k), so that a member does not depend on how many others are drawn. A range with min = max is a fixed value.
struct LaserFamily {
  std::size_t count = 0;
  std::uint64_t seed = 1;
  std::map<std::string, std::pair<double, double>> ranges;  ///< key (family_keys()) -> [min, max] in its unit
  /// The members' raster pixel, m (the same for all; not drawn); 0: the `shaped:` default (ShapedLaser::pixel_m).
  /// The raster's pixel count sets an image's cost: 20 um instead of 10 um makes it about four times cheaper, and
  /// still resolves a spot whose finest structure (edge, grain, hot spot, ring period) is several pixels.
  double pixel_m = 0.0;
  /// Keys drawn uniformly in the logarithm over their range (min > 0) instead of linearly: a parameter whose effect
  /// goes with its ratio, such as the edge order (orders 1 to 2 change a spot as much as orders 10 to 20), gets as
  /// many members per factor of two at either end. Any key of family_keys() but hotspots (an integer).
  std::set<std::string> log_scale;
};
/// The range keys of a family and their units: r_mm, order, ellipticity, angle_deg, offset_mm (the centroid's
/// distance from the axis, at a uniform direction), hotspots, hotspot_size_mm, hotspot_amp, rings, ring_period_mm,
/// speckle, grain_um, gradient, halo, halo_width_mm, clip_mm.
const std::vector<std::string>& family_keys();
/// The uniform coordinates behind one member: one per key of family_keys() (in that order, used or not), then the
/// direction of the centroid offset and the direction of the intensity gradient.
inline constexpr std::size_t kFamilyDimensions = 18;
/// Member k of a family from its coordinates u (each in [0, 1)): a range [min, max] maps u linearly (hotspots
/// uniformly onto the integers floor(min) .. floor(max); a key of log_scale to min (max / min)^u); the member's own
/// random structure (hot spots' places, speckle) is seeded by (family seed, k). What draw_family and a sampled scan (a
/// Latin hypercube or Sobol' point per member) both call. The ranges are not checked here (draw_family checks them).
ShapedLaser family_member(const LaserFamily& family, std::size_t k, const std::array<double, kFamilyDimensions>& u);
/// The members' parameters; InputError for an unknown key, min > max, a range outside the parameter's domain, or a
/// log_scale key that is unknown, hotspots, without a range or with min <= 0.
std::vector<ShapedLaser> draw_family(const LaserFamily& family, const std::string& where);

}  // namespace photoinj::physics
