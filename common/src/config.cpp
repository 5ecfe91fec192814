// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/common/config.hpp"

#include <cmath>
#include <sstream>

namespace photoinj {

namespace {
std::string location(const std::string& file, const toml::source_region& src) {
  std::ostringstream os;
  os << file;
  if (src.begin.line > 0) os << ':' << src.begin.line << ':' << src.begin.column;
  return os.str();
}
}  // namespace

toml::table parse_toml_file(const std::string& path) {
  try {
    return toml::parse_file(path);
  } catch (const toml::parse_error& err) {
    throw InputError(location(path, err.source()) + ": " + std::string(err.description()));
  } catch (const std::exception& err) {
    throw InputError(path + ": cannot read: " + err.what());
  }
}

toml::table parse_toml_string(std::string_view text, const std::string& source_name) {
  try {
    return toml::parse(text, source_name);
  } catch (const toml::parse_error& err) {
    throw InputError(location(source_name, err.source()) + ": " + std::string(err.description()));
  }
}

ConfigTable::ConfigTable(const toml::table& table, std::string file, std::string prefix)
    : table_(&table), file_(std::move(file)), prefix_(std::move(prefix)) {}

bool ConfigTable::contains(std::string_view key) const { return table_->contains(key); }

std::string ConfigTable::dotted(std::string_view key) const {
  return prefix_.empty() ? std::string(key) : prefix_ + "." + std::string(key);
}

std::string ConfigTable::where(std::string_view key) const {
  const toml::node* node = table_->get(key);
  const toml::source_region src = node ? node->source() : table_->source();
  return location(file_, src) + ": key '" + dotted(key) + "'";
}

void ConfigTable::fail(std::string_view key, std::string_view reason) const {
  throw InputError(where(key) + ": " + std::string(reason));
}

const toml::node* ConfigTable::lookup(std::string_view key) {
  used_.insert(std::string(key));
  return table_->get(key);
}

template <class T>
T ConfigTable::convert(const toml::node& node, std::string_view key) const {
  if constexpr (std::is_same_v<T, double>) {
    if (auto v = node.value_exact<double>()) {
      if (!std::isfinite(*v)) fail(key, "must be finite");
      return *v;
    }
    if (auto v = node.value_exact<std::int64_t>()) return static_cast<double>(*v);
    fail(key, "must be a number");
  } else if constexpr (std::is_same_v<T, std::int64_t>) {
    if (auto v = node.value_exact<std::int64_t>()) return *v;
    fail(key, "must be an integer");
  } else if constexpr (std::is_same_v<T, bool>) {
    if (auto v = node.value_exact<bool>()) return *v;
    fail(key, "must be true or false");
  } else if constexpr (std::is_same_v<T, std::string>) {
    if (auto v = node.value_exact<std::string>()) return *v;
    fail(key, "must be a string");
  } else {
    static_assert(sizeof(T) == 0, "unsupported config type");
  }
}

template <class T>
T ConfigTable::required(std::string_view key) {
  const toml::node* node = lookup(key);
  if (!node) throw InputError(location(file_, table_->source()) + ": missing required key '" + dotted(key) + "'");
  return convert<T>(*node, key);
}

template <class T>
std::optional<T> ConfigTable::optional(std::string_view key) {
  const toml::node* node = lookup(key);
  if (!node) return std::nullopt;
  return convert<T>(*node, key);
}

template <class T>
T ConfigTable::get(std::string_view key, T fallback) {
  auto v = optional<T>(key);
  return v ? *v : fallback;
}

template <class T>
std::vector<T> ConfigTable::array(std::string_view key) {
  const toml::node* node = lookup(key);
  if (!node) throw InputError(location(file_, table_->source()) + ": missing required key '" + dotted(key) + "'");
  const toml::array* arr = node->as_array();
  if (!arr) fail(key, "must be an array");
  std::vector<T> out;
  for (const toml::node& item : *arr) out.push_back(convert<T>(item, key));
  return out;
}

std::optional<ConfigTable> ConfigTable::table(std::string_view key) {
  const toml::node* node = lookup(key);
  if (!node) return std::nullopt;
  const toml::table* t = node->as_table();
  if (!t) fail(key, "must be a table");
  return ConfigTable(*t, file_, dotted(key));
}

std::vector<ConfigTable> ConfigTable::tables(std::string_view key) {
  const toml::node* node = lookup(key);
  std::vector<ConfigTable> out;
  if (!node) return out;
  const toml::array* arr = node->as_array();
  if (!arr) fail(key, "must be an array of tables");
  std::size_t i = 0;
  for (const toml::node& item : *arr) {
    const toml::table* t = item.as_table();
    if (!t) fail(key, "must be an array of tables");
    out.emplace_back(*t, file_, dotted(key) + "[" + std::to_string(i++) + "]");
  }
  return out;
}

void ConfigTable::finish() const {
  for (const auto& [k, v] : *table_) {
    if (!used_.count(k.str())) {
      throw InputError(location(file_, v.source()) + ": unknown key '" + dotted(k.str()) + "'");
    }
  }
}

template double ConfigTable::required<double>(std::string_view);
template std::int64_t ConfigTable::required<std::int64_t>(std::string_view);
template bool ConfigTable::required<bool>(std::string_view);
template std::string ConfigTable::required<std::string>(std::string_view);
template double ConfigTable::get<double>(std::string_view, double);
template std::int64_t ConfigTable::get<std::int64_t>(std::string_view, std::int64_t);
template bool ConfigTable::get<bool>(std::string_view, bool);
template std::string ConfigTable::get<std::string>(std::string_view, std::string);
template std::optional<double> ConfigTable::optional<double>(std::string_view);
template std::optional<std::int64_t> ConfigTable::optional<std::int64_t>(std::string_view);
template std::optional<bool> ConfigTable::optional<bool>(std::string_view);
template std::optional<std::string> ConfigTable::optional<std::string>(std::string_view);
template std::vector<double> ConfigTable::array<double>(std::string_view);
template std::vector<std::int64_t> ConfigTable::array<std::int64_t>(std::string_view);
template std::vector<std::string> ConfigTable::array<std::string>(std::string_view);

}  // namespace photoinj
