// SPDX-License-Identifier: GPL-3.0-or-later
// placeholder translation unit so the library target exists before its sources land; removed when they do.
