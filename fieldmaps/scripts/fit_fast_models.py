#!/usr/bin/python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Fits the embedded FAST field models of fieldmaps/src/fast_models.cpp to the public reference maps.

Usage: /usr/bin/python3 fieldmaps/scripts/fit_fast_models.py [MAPS_DIR]

MAPS_DIR is a directory holding the public maps named below. Reads (never copies) the SUPERFISH/POISSON on-axis
maps of the NIUaard/FAST start-to-end set (P. Piot) and prints the
coefficients that fast_models.cpp embeds, with the RMS and max deviation of each model from its map:
  - gun (rfgun_SF2013.dat): cosine series  e(z) = sum_{n<N} a_n cos(n pi z / L), 0 <= z <= L = 0.265 m
    (the even extension about the cathode makes e'(0) = 0, the boundary condition on a conducting plane);
  - TESLA 9-cell (tesla_SF2013.dat): Fourier series on [-L, L], L = 0.71778 m, period 2L,
    e(z) = sum_{n<N} a_n cos(n pi z / L) + sum_{1<=n<N} b_n sin(n pi z / L), constrained to e(+-L) = 0;
    (both as IMPACT-T's rfdata Fourier representation of on-axis fields, J. Qiang et al., PRSTAB 9 (2006) 044204)
  - bucked solenoid pair (fastbothsol_main100A.dat): two effective thick air-core coils (inner radius, radial
    thickness >= 1 cm, length, centre for each), the bucking current solved for Bz(0) = 0, the pair normalized
    to its peak. The iron yoke of astasolasblt.am makes the effective dimensions differ from the windings.
"""
import sys
import numpy as np
from scipy.optimize import least_squares

if len(sys.argv) < 2:
    sys.exit("usage: fit_fast_models.py DIR  (DIR: the public FAST start-to-end set's field maps)")
ref = sys.argv[1]
np.set_printoptions(precision=12)


def load(name):
    d = np.loadtxt(f'{ref}/{name}')
    z, v = d[:, 0], d[:, 1]
    return z, v / np.max(np.abs(v))


def report(name, model, v):
    e = model - v
    print(f'// {name}: rms {100*np.sqrt(np.mean(e*e)):.4f}% of peak, max {100*np.max(np.abs(e)):.4f}%')


def cpp(name, c):
    print(f'constexpr double {name}[{len(c)}] = {{')
    for i in range(0, len(c), 4):
        print('    ' + ', '.join(f'{x:.12e}' for x in c[i:i + 4]) + ',')
    print('};')


# gun
z, v = load('rfgun_SF2013.dat')
L = 0.265
N = 30
A = np.cos(np.outer(z, np.arange(N)) * np.pi / L)
a, *_ = np.linalg.lstsq(A, v, rcond=None)
a /= -np.sum(a)  # e(0) = -1 exactly: the map's max |Ez| is on the cathode, negative in the SUPERFISH sign
report('gun', A @ a, v)
cpp('kGunCos', a)

# TESLA
z, v = load('tesla_SF2013.dat')
L = 0.71778
N = 60
n = np.arange(N)
A = np.hstack([np.cos(np.outer(z, n) * np.pi / L), np.sin(np.outer(z, n[1:]) * np.pi / L)])
w = 1e3  # heavy rows: e(-L) = e(L) = 0 so that the profile does not jump where the cavity model ends
Ae = np.vstack([A, w * np.hstack([np.cos(n * np.pi), np.zeros(N - 1)]),
                w * np.hstack([np.cos(-n * np.pi), np.zeros(N - 1)])])
c, *_ = np.linalg.lstsq(Ae, np.concatenate([v, [0.0, 0.0]]), rcond=None)
zz = np.linspace(-L, L, 200001)
Azz = np.hstack([np.cos(np.outer(zz, n) * np.pi / L), np.sin(np.outer(zz, n[1:]) * np.pi / L)])
c /= np.max(np.abs(Azz @ c))
report('tesla', A @ c, v)
cpp('kTeslaCos', c[:N])
cpp('kTeslaSin', c[N:])


# bucked pair
def G(u, a1, a2):
    return u * np.log((a2 + np.sqrt(a2 * a2 + u * u)) / (a1 + np.sqrt(a1 * a1 + u * u)))


def coil(z, a1, a2, L, zc):  # Bz / (mu0 N I), thick coil
    return 0.5 * (G(zc + L / 2 - z, a1, a2) - G(zc - L / 2 - z, a1, a2)) / L / (a2 - a1)


z, v = load('fastbothsol_main100A.dat')


def shape(p, z):
    m = coil(z, p[0], p[0] + p[1], p[2], p[3])
    b = coil(z, p[4], p[4] + p[5], p[6], p[7])
    k = -coil(0.0, p[0], p[0] + p[1], p[2], p[3]) / coil(0.0, p[4], p[4] + p[5], p[6], p[7])
    return m + k * b


zz = np.linspace(-0.5, 1.5, 20001)
res = lambda p: shape(p, z) / np.max(np.abs(shape(p, zz))) - v
# start: the windings of astasolasblt.am (cm -> m): r 0.1430..0.2522, length 0.0624, centres 0.1757, -0.0677
p0 = [0.143, 0.109, 0.0624, 0.1757, 0.143, 0.109, 0.0624, -0.0677]
r = least_squares(res, p0, bounds=([0.02, 0.01, 0.01, 0.1, 0.02, 0.01, 0.01, -0.3], [0.4, 0.3, 0.4, 0.3, 0.4, 0.3, 0.4, 0.0]),
                  x_scale='jac')
report('solenoid pair', res(r.x) + v, v)
print('// main: r_inner, r_outer, length, z_center =', r.x[0], r.x[0] + r.x[1], r.x[2], r.x[3])
print('// bucking: r_inner, r_outer, length, z_center =', r.x[4], r.x[4] + r.x[5], r.x[6], r.x[7])
