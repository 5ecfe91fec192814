// SPDX-License-Identifier: GPL-3.0-or-later
// The built-in beamlines, embedded so that `--beamline fast` and `--beamline drift` need no file. Keep this text
// identical to beamlines/fast.toml and beamlines/drift.toml (tests/fieldmaps/test_beamline.cpp compares the fields).
#include "photoinj/fieldmaps/builtin_beamlines.hpp"

namespace photoinj::fieldmaps {

std::string_view builtin_fast_toml() {
  static constexpr std::string_view text =
      R"toml(# The FAST photoinjector, cathode (z = 0) to z = 8 m: the readable equivalent of the built-in beamline `fast`
# (photoinj --beamline fast needs no file; a test checks that this file gives the same fields).
# Numbers from the public FAST start-to-end set (NIUaard/FAST, P. Piot: the ASTRA deck round_1nC.in) and the seed paper;
# the schema is described in docs/physics.md, "Beamline files". Lengths in m, fields in V/m and T.
name = "fast"
z_end_m = 8.0

# 1.5-cell L-band gun: 1.3 GHz, 40 MV/m peak on the cathode (round_1nC.in: MaxE(1) = 40, Nue(1) = 1.3,
# C_pos(1) = 0). The tracker auto-phases it to crest; phase_deg is only the start value.
[[element]]
name = "gun"
type = "rf_cavity"
model = "fast_gun"            # embedded fit to rfgun_SF2013.dat; or: file = "rfgun.dat", format = "astra"
origin_m = 0.0
frequency_Hz = 1.3e9
peak_V_per_m = 40.0e6
phase_deg = 0.0
crest_offset_deg = 0.0
autophase = true

# Main solenoid and bucking coil: nominal peak Bz 0.18 T (1.8 kG, the seed paper's nominal; the deck's MaxB is
# 0.17766 T) at z ~ 0.176 m, bucked to Bz = 0 on the cathode at every strength.
[[element]]
name = "solenoid"
type = "bucked_solenoid"
model = "fast_bucked_solenoid"  # embedded effective coils fitted to fastbothsol_main100A.dat
peak_T = 0.18
z_cathode_m = 0.0

# Capture cavities: TESLA 9-cell, on crest (round_1nC.in: MaxE(2) = 34.29, C_pos(2) = 2.7976; MaxE(3) = 44.0,
# C_pos(3) = 5.5008).
[[element]]
name = "cc1"
type = "rf_cavity"
model = "tesla_9cell"         # embedded fit to tesla_SF2013.dat
origin_m = 2.7976
frequency_Hz = 1.3e9
peak_V_per_m = 34.29e6
phase_deg = 0.0
crest_offset_deg = 0.0
autophase = true

[[element]]
name = "cc2"
type = "rf_cavity"
model = "tesla_9cell"
origin_m = 5.5008
frequency_Hz = 1.3e9
peak_V_per_m = 44.0e6
phase_deg = 0.0
crest_offset_deg = 0.0
autophase = true

# Screens (round_1nC.in Screen(1..3); its fourth, 8.20 m, lies beyond z_end).
[[screen]]
name = "gun_exit"
z_m = 0.50

[[screen]]
name = "cc1_exit"
z_m = 4.15

[[screen]]
name = "cc2_exit"
z_m = 6.20

# Beam-pipe radius against z, piecewise linear between nodes (constant beyond the ends). Metal surfaces from the
# SUPERFISH geometry files (cm in the files): the gun from pitz.am, the cavities from tesla9cell.am (cavity centre
# at half its 143.556 cm length). Rounded iris noses are represented by their end points and 45-degree points;
# near-vertical walls by two nodes 0.01 mm apart. Where the reference has no geometry (drifts), the adjacent
# documented bore is continued; these are assumptions, labelled as such.
[aperture]
nodes = [
  # gun (pitz.am): cathode plane, half cell, iris 1 (25 mm), full cell, iris 2 (30 mm), coaxial coupler
  { z_m = 0.000000, radius_m = 0.085000, label = "gun cathode plane edge" },
  { z_m = 0.005000, radius_m = 0.090148, label = "gun half-cell wall" },
  { z_m = 0.050000, radius_m = 0.090148, label = "gun half-cell wall" },
  { z_m = 0.055000, radius_m = 0.085148, label = "gun half-cell corner" },
  { z_m = 0.055010, radius_m = 0.035000, label = "gun iris 1 upstream face" },
  { z_m = 0.057929, radius_m = 0.027929, label = "gun iris 1 nose" },
  { z_m = 0.065000, radius_m = 0.025000, label = "gun iris 1 (25 mm)" },
  { z_m = 0.072071, radius_m = 0.027929, label = "gun iris 1 nose" },
  { z_m = 0.075000, radius_m = 0.035000, label = "gun iris 1 downstream face" },
  { z_m = 0.075010, radius_m = 0.085488, label = "gun full-cell corner" },
  { z_m = 0.080000, radius_m = 0.090488, label = "gun full-cell wall" },
  { z_m = 0.170000, radius_m = 0.090488, label = "gun full-cell wall" },
  { z_m = 0.175000, radius_m = 0.085488, label = "gun full-cell corner" },
  { z_m = 0.175010, radius_m = 0.040000, label = "gun iris 2 upstream face" },
  { z_m = 0.177929, radius_m = 0.032929, label = "gun iris 2 nose" },
  { z_m = 0.185000, radius_m = 0.030000, label = "gun iris 2 (30 mm)" },
  { z_m = 0.192071, radius_m = 0.032929, label = "gun iris 2 nose" },
  { z_m = 0.212500, radius_m = 0.048836, label = "gun exit taper" },
  { z_m = 0.212510, radius_m = 0.019250, label = "coupler inner-conductor nose" },
  { z_m = 0.215000, radius_m = 0.016750, label = "coax coupler bore (16.75 mm)" },
  { z_m = 0.265000, radius_m = 0.016750, label = "coax coupler bore, end of pitz.am" },
  # drift gun -> CC1: no geometry in the reference; the coupler bore is continued (assumption, conservative)
  { z_m = 2.079808, radius_m = 0.016750, label = "drift (assumed coupler bore)" },
  # CC1: tesla9cell.am shifted to the cavity centre 2.7976 m
  { z_m = 2.079818, radius_m = 0.039000, label = "CC1 upstream beam tube" },
  { z_m = 2.279818, radius_m = 0.039000, label = "CC1 upstream beam tube end" },
  { z_m = 2.337211, radius_m = 0.103385, label = "CC1 cell 1 equator" },
  { z_m = 2.394604, radius_m = 0.035000, label = "CC1 iris 1" },
  { z_m = 2.452141, radius_m = 0.103385, label = "CC1 cell 2 equator" },
  { z_m = 2.509678, radius_m = 0.035000, label = "CC1 iris 2" },
  { z_m = 2.567215, radius_m = 0.103385, label = "CC1 cell 3 equator" },
  { z_m = 2.624752, radius_m = 0.035000, label = "CC1 iris 3" },
  { z_m = 2.682289, radius_m = 0.103385, label = "CC1 cell 4 equator" },
  { z_m = 2.739827, radius_m = 0.035000, label = "CC1 iris 4" },
  { z_m = 2.797364, radius_m = 0.103385, label = "CC1 cell 5 equator" },
  { z_m = 2.854901, radius_m = 0.035000, label = "CC1 iris 5" },
  { z_m = 2.912438, radius_m = 0.103385, label = "CC1 cell 6 equator" },
  { z_m = 2.969975, radius_m = 0.035000, label = "CC1 iris 6" },
  { z_m = 3.027512, radius_m = 0.103385, label = "CC1 cell 7 equator" },
  { z_m = 3.085049, radius_m = 0.035000, label = "CC1 iris 7" },
  { z_m = 3.142586, radius_m = 0.103385, label = "CC1 cell 8 equator" },
  { z_m = 3.200123, radius_m = 0.035000, label = "CC1 iris 8" },
  { z_m = 3.257753, radius_m = 0.103385, label = "CC1 cell 9 equator" },
  { z_m = 3.315382, radius_m = 0.039000, label = "CC1 downstream beam tube" },
  { z_m = 3.515382, radius_m = 0.039000, label = "CC1 downstream beam tube end" },
  # drift CC1 -> CC2: no geometry in the reference; the TESLA beam tube is continued (assumption)
  # CC2: tesla9cell.am shifted to the cavity centre 5.5008 m
  { z_m = 4.783018, radius_m = 0.039000, label = "CC2 upstream beam tube" },
  { z_m = 4.983018, radius_m = 0.039000, label = "CC2 upstream beam tube end" },
  { z_m = 5.040411, radius_m = 0.103385, label = "CC2 cell 1 equator" },
  { z_m = 5.097804, radius_m = 0.035000, label = "CC2 iris 1" },
  { z_m = 5.155341, radius_m = 0.103385, label = "CC2 cell 2 equator" },
  { z_m = 5.212878, radius_m = 0.035000, label = "CC2 iris 2" },
  { z_m = 5.270415, radius_m = 0.103385, label = "CC2 cell 3 equator" },
  { z_m = 5.327952, radius_m = 0.035000, label = "CC2 iris 3" },
  { z_m = 5.385489, radius_m = 0.103385, label = "CC2 cell 4 equator" },
  { z_m = 5.443027, radius_m = 0.035000, label = "CC2 iris 4" },
  { z_m = 5.500564, radius_m = 0.103385, label = "CC2 cell 5 equator" },
  { z_m = 5.558101, radius_m = 0.035000, label = "CC2 iris 5" },
  { z_m = 5.615638, radius_m = 0.103385, label = "CC2 cell 6 equator" },
  { z_m = 5.673175, radius_m = 0.035000, label = "CC2 iris 6" },
  { z_m = 5.730712, radius_m = 0.103385, label = "CC2 cell 7 equator" },
  { z_m = 5.788249, radius_m = 0.035000, label = "CC2 iris 7" },
  { z_m = 5.845786, radius_m = 0.103385, label = "CC2 cell 8 equator" },
  { z_m = 5.903323, radius_m = 0.035000, label = "CC2 iris 8" },
  { z_m = 5.960953, radius_m = 0.103385, label = "CC2 cell 9 equator" },
  { z_m = 6.018582, radius_m = 0.039000, label = "CC2 downstream beam tube" },
  { z_m = 6.218582, radius_m = 0.039000, label = "CC2 downstream beam tube end" },
  # downstream of CC2 to z_end: the TESLA beam tube continued (assumption)
  { z_m = 8.000000, radius_m = 0.039000, label = "drift (assumed TESLA beam tube)" },
]

# [tracking] and [space_charge] tables, when present, belong to the tracker (physics/) and are parsed there.
)toml";
  return text;
}

std::string_view builtin_drift_toml() {
  static constexpr std::string_view text =
      R"toml(# Free space: no fields, no apertures. The readable equivalent of the built-in beamline `drift`.
name = "drift"
z_end_m = 10.0

[[screen]]
name = "end"
z_m = 1.0
)toml";
  return text;
}

}  // namespace photoinj::fieldmaps
