#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Reading TOML configuration (toml++). Every subsystem has one config struct, parsed in one function that walks a
// ConfigTable; a ConfigTable remembers which keys were read, so `finish()` can reject any unknown key. Every error
// names the file, the line and the dotted key: "scan.toml:7:1: key 'solenoid.step': must be positive".

#include <cstdint>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <toml++/toml.h>

#include "photoinj/common/error.hpp"

namespace photoinj {

/// Parses a TOML file; a syntax error becomes an InputError "FILE:LINE:COL: reason".
toml::table parse_toml_file(const std::string& path);
/// Parses TOML text; `source_name` stands in for the file name in errors.
toml::table parse_toml_string(std::string_view text, const std::string& source_name);

class ConfigTable {
 public:
  /// `file` names the source in errors; `prefix` is the dotted path of this table ("" at the root).
  ConfigTable(const toml::table& table, std::string file, std::string prefix = "");

  bool contains(std::string_view key) const;

  /// A required scalar: std::string, double (integers accepted; NaN/inf rejected), std::int64_t or bool.
  template <class T>
  T required(std::string_view key);
  /// An optional scalar with a default.
  template <class T>
  T get(std::string_view key, T fallback);
  template <class T>
  std::optional<T> optional(std::string_view key);
  /// An array of scalars (each element typed as for required<T>).
  template <class T>
  std::vector<T> array(std::string_view key);
  /// A sub-table; errors if present with another type.
  std::optional<ConfigTable> table(std::string_view key);
  /// An array of tables ([[key]] in TOML).
  std::vector<ConfigTable> tables(std::string_view key);

  /// Throws InputError for the first key that was never read: "FILE:LINE:COL: unknown key 'a.b'".
  void finish() const;

  /// "FILE:LINE:COL: key 'prefix.key'" for messages about a value already read.
  std::string where(std::string_view key) const;
  /// Throws InputError "where(key): reason".
  [[noreturn]] void fail(std::string_view key, std::string_view reason) const;

  const std::string& file() const { return file_; }
  const toml::table& raw() const { return *table_; }

 private:
  const toml::node* lookup(std::string_view key);
  std::string dotted(std::string_view key) const;
  template <class T>
  T convert(const toml::node& node, std::string_view key) const;

  const toml::table* table_;
  std::string file_;
  std::string prefix_;
  std::set<std::string, std::less<>> used_;
};

}  // namespace photoinj
