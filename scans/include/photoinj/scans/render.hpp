#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Virtual-cathode image files (OpenCV): the rendered laser density, optionally with detector effects, written as an
// 8/16-bit PNG or an 8/16/32-bit TIFF.

#include <cstdint>
#include <string>
#include <vector>

namespace photoinj::scans {

/// What a real virtual-cathode camera adds; all off by default (the CNN is trained on clean images).
struct DetectorEffects {
  double blur_m = 0.0;     ///< rms of a Gaussian point-spread function on the cathode, m (0: none)
  double noise = 0.0;      ///< rms of additive Gaussian read noise, as a fraction of full scale (0: none)
  std::uint64_t seed = 1;  ///< seed of the noise (every draw seeded: the same image every time)
};

/// Applies blur, then noise, then clips to [0, 1]; `image` is size_px x size_px covering fov_m.
void apply_detector_effects(std::vector<float>& image, int size_px, double fov_m, const DetectorEffects& effects);

/// Writes a [height, width] image with values in [0, 1] (clipped) scaled to full scale of `bits`:
/// .png: 8 or 16; .tif/.tiff: 8, 16 or 32 (32 = float, values as they are). Other extensions, depths or an
/// unwritable path are InputErrors naming the path.
void write_image(const std::string& path, const std::vector<float>& image, int width, int height, int bits);

}  // namespace photoinj::scans
