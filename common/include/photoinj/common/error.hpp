#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Error types. Every error that reaches the user is one line that names the file, the key or value at fault, and
// the reason; `photoinj` prints what() and exits non-zero.

#include <stdexcept>
#include <string>

namespace photoinj {

/// Base of every photoinj error.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Bad user input: a config, a file, a command-line value. The message names what is at fault.
class InputError : public Error {
 public:
  using Error::Error;
};

/// A numerical failure (integrator, solver) that is not the user's fault.
class NumericalError : public Error {
 public:
  using Error::Error;
};

/// Throws InputError("<where>: <what>") unless `ok`.
inline void require(bool ok, const std::string& where, const std::string& what) {
  if (!ok) throw InputError(where.empty() ? what : where + ": " + what);
}

}  // namespace photoinj
