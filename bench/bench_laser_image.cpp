// SPDX-License-Identifier: GPL-3.0-or-later
// Laser-image generation: the wall time to make one virtual-cathode image of a family member (the `shaped:` raster
// and its rendering to the scan's image, scans::render_laser: what a scan does once per laser and the tracker's
// emission does once per point), over the members of a scan file's family, on one thread. Prints the median, the
// 10th and 90th percentiles and the mean per image. Figures go to docs/performance.md.
//
//   bench_laser_image [--scan FILE (examples/scans/gun_sampled.toml)] [--members K (200)] [--runs R (3)]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "photoinj/scans/config.hpp"
#include "photoinj/scans/scan.hpp"

int main(int argc, char** argv) {
  std::string scan = "examples/scans/gun_sampled.toml";
  std::size_t members = 200;
  int runs = 3;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    if (k == "--scan") {
      scan = argv[i + 1];
    } else if (k == "--members") {
      members = std::strtoul(argv[i + 1], nullptr, 10);
    } else if (k == "--runs") {
      runs = std::atoi(argv[i + 1]);
    } else {
      std::fprintf(stderr, "bench_laser_image: unknown option %s\n", k.c_str());
      return 2;
    }
  }
  const auto c = photoinj::scans::parse_scan_file(scan);
  if (c.family_count == 0) {
    std::fprintf(stderr, "bench_laser_image: %s has no [laser_family]\n", scan.c_str());
    return 2;
  }
  members = std::min(members, c.family_count);
  const std::size_t first = c.lasers.size() - c.family_count;
  std::vector<double> ms;
  double checksum = 0.0;
  for (int r = 0; r < runs; ++r)
    for (std::size_t k = 0; k < members; ++k) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto img = photoinj::scans::render_laser(c.lasers[first + k], c.image.size_px, c.image.fov_m);
      const auto t1 = std::chrono::steady_clock::now();
      ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
      checksum += img[img.size() / 2];
    }
  std::vector<double> s = ms;
  std::sort(s.begin(), s.end());
  double mean = 0.0;
  for (double v : s) mean += v;
  mean /= static_cast<double>(s.size());
  std::printf(
      "%s: %zu members x %d runs, %d x %d px over %.3g mm: median %.2f ms, p10 %.2f, p90 %.2f, mean %.2f ms per "
      "image (checksum %.9g)\n",
      scan.c_str(), members, runs, c.image.size_px, c.image.size_px, c.image.fov_m * 1e3, s[s.size() / 2],
      s[s.size() / 10], s[s.size() * 9 / 10], mean, checksum);
}
