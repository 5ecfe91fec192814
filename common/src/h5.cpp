// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/common/h5.hpp"

#include <cstring>

#include "photoinj/common/error.hpp"

namespace photoinj::h5 {

namespace {
// HDF5 prints its error stack to stderr by default; photoinj reports errors itself.
struct SilenceHdf5 {
  SilenceHdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }
};
const SilenceHdf5 silence_hdf5;
}  // namespace

void Handle::reset() {
  if (id_ < 0) return;
  switch (H5Iget_type(id_)) {
    case H5I_FILE: H5Fclose(id_); break;
    case H5I_GROUP: H5Gclose(id_); break;
    case H5I_DATASET: H5Dclose(id_); break;
    case H5I_DATASPACE: H5Sclose(id_); break;
    case H5I_DATATYPE: H5Tclose(id_); break;
    case H5I_ATTR: H5Aclose(id_); break;
    case H5I_GENPROP_LST: H5Pclose(id_); break;
    default: break;
  }
  id_ = H5I_INVALID_HID;
}

std::string name_of(hid_t obj) {
  char buf[1024] = {0};
  std::string file;
  if (H5Fget_name(obj, buf, sizeof buf) > 0) file = buf;
  std::memset(buf, 0, sizeof buf);
  std::string object;
  if (H5Iget_name(obj, buf, sizeof buf) > 0) object = buf;
  if (object.empty() || object == "/") return file;
  return file + ":" + object;
}

hid_t check(hid_t status, const char* function, const std::string& what) {
  if (status < 0) throw Error(what + ": HDF5 " + function + " failed");
  return status;
}

Handle create_file(const std::string& path) {
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (f < 0) throw InputError(path + ": cannot create HDF5 file (is the directory writable?)");
  return Handle(f);
}

Handle open_file(const std::string& path, bool writable) {
  if (H5Fis_hdf5(path.c_str()) <= 0) throw InputError(path + ": not a readable HDF5 file");
  hid_t f = H5Fopen(path.c_str(), writable ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) throw InputError(path + ": cannot open HDF5 file");
  return Handle(f);
}

void flush(hid_t file) { check(H5Fflush(file, H5F_SCOPE_GLOBAL), "H5Fflush", name_of(file)); }

bool exists(hid_t loc, const std::string& path) {
  // Walk the path so that a missing intermediate group is "false", not an error.
  std::string partial;
  std::size_t pos = 0;
  while (pos <= path.size()) {
    std::size_t next = path.find('/', pos);
    if (next == std::string::npos) next = path.size();
    std::string part = path.substr(pos, next - pos);
    if (!part.empty()) {
      partial += (partial.empty() && path[0] != '/' ? "" : "/") + part;
      if (H5Lexists(loc, partial.c_str(), H5P_DEFAULT) <= 0) return false;
    }
    pos = next + 1;
  }
  return true;
}

Handle group(hid_t loc, const std::string& path, bool create) {
  if (exists(loc, path)) return Handle(check(H5Gopen2(loc, path.c_str(), H5P_DEFAULT), "H5Gopen2", path));
  if (!create) throw InputError(name_of(loc) + ": missing group '" + path + "'");
  Handle lcpl(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(lcpl, 1);
  return Handle(check(H5Gcreate2(loc, path.c_str(), lcpl, H5P_DEFAULT, H5P_DEFAULT), "H5Gcreate2", path));
}

Handle open_dataset(hid_t loc, const std::string& path) {
  if (!exists(loc, path)) throw InputError(name_of(loc) + ": missing dataset '" + path + "'");
  return Handle(check(H5Dopen2(loc, path.c_str(), H5P_DEFAULT), "H5Dopen2", path));
}

std::vector<hsize_t> shape(hid_t loc, const std::string& path) {
  Handle ds = open_dataset(loc, path);
  Handle space(H5Dget_space(ds));
  int rank = H5Sget_simple_extent_ndims(space);
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  return dims;
}

template <>
hid_t native_type<double>() {
  return H5T_NATIVE_DOUBLE;
}
template <>
hid_t native_type<float>() {
  return H5T_NATIVE_FLOAT;
}
template <>
hid_t native_type<std::int8_t>() {
  return H5T_NATIVE_INT8;
}
template <>
hid_t native_type<std::uint8_t>() {
  return H5T_NATIVE_UINT8;
}
template <>
hid_t native_type<std::int32_t>() {
  return H5T_NATIVE_INT32;
}
template <>
hid_t native_type<std::int64_t>() {
  return H5T_NATIVE_INT64;
}
template <>
hid_t native_type<std::uint64_t>() {
  return H5T_NATIVE_UINT64;
}

template <class T>
void write(hid_t loc, const std::string& path, const T* data, const std::vector<hsize_t>& dims) {
  const std::string what = name_of(loc) + ":" + path;
  Handle space(check(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), "H5Screate_simple", what));
  if (exists(loc, path)) check(H5Ldelete(loc, path.c_str(), H5P_DEFAULT), "H5Ldelete", what);
  Handle lcpl(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(lcpl, 1);
  Handle ds(check(H5Dcreate2(loc, path.c_str(), native_type<T>(), space, lcpl, H5P_DEFAULT, H5P_DEFAULT), "H5Dcreate2",
                  what));
  hsize_t total = 1;
  for (hsize_t d : dims) total *= d;
  if (total > 0) check(H5Dwrite(ds, native_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "H5Dwrite", what);
}

template <class T>
void write_range(hid_t loc, const std::string& path, hsize_t offset, const T* data, hsize_t count) {
  const std::string what = name_of(loc) + ":" + path;
  Handle ds = open_dataset(loc, path);
  Handle file_space(H5Dget_space(ds));
  check(H5Sselect_hyperslab(file_space, H5S_SELECT_SET, &offset, nullptr, &count, nullptr), "H5Sselect_hyperslab",
        what);
  Handle mem_space(H5Screate_simple(1, &count, nullptr));
  check(H5Dwrite(ds, native_type<T>(), mem_space, file_space, H5P_DEFAULT, data), "H5Dwrite", what);
}

template <class T>
std::vector<T> read(hid_t loc, const std::string& path, std::vector<hsize_t>* dims) {
  std::vector<hsize_t> d = shape(loc, path);
  hsize_t total = 1;
  for (hsize_t x : d) total *= x;
  std::vector<T> out(total);
  Handle ds = open_dataset(loc, path);
  if (total > 0)
    check(H5Dread(ds, native_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), "H5Dread",
          name_of(loc) + ":" + path);
  if (dims) *dims = d;
  return out;
}

#define PHOTOINJ_H5_INSTANTIATE(T)                                                          \
  template void write<T>(hid_t, const std::string&, const T*, const std::vector<hsize_t>&); \
  template void write_range<T>(hid_t, const std::string&, hsize_t, const T*, hsize_t);      \
  template std::vector<T> read<T>(hid_t, const std::string&, std::vector<hsize_t>*);
PHOTOINJ_H5_INSTANTIATE(double)
PHOTOINJ_H5_INSTANTIATE(float)
PHOTOINJ_H5_INSTANTIATE(std::int8_t)
PHOTOINJ_H5_INSTANTIATE(std::uint8_t)
PHOTOINJ_H5_INSTANTIATE(std::int32_t)
PHOTOINJ_H5_INSTANTIATE(std::int64_t)
PHOTOINJ_H5_INSTANTIATE(std::uint64_t)
#undef PHOTOINJ_H5_INSTANTIATE

namespace {
Handle fixed_string_type(std::size_t length) {
  Handle t(H5Tcopy(H5T_C_S1));
  H5Tset_size(t, length == 0 ? 1 : length);
  H5Tset_strpad(t, H5T_STR_NULLPAD);
  H5Tset_cset(t, H5T_CSET_ASCII);
  return t;
}
}  // namespace

void write_strings(hid_t loc, const std::string& path, const std::vector<std::string>& values) {
  const std::string what = name_of(loc) + ":" + path;
  std::size_t width = 1;
  for (const auto& v : values) width = std::max(width, v.size());
  std::vector<char> buf(values.size() * width, '\0');
  for (std::size_t i = 0; i < values.size(); ++i) std::memcpy(&buf[i * width], values[i].data(), values[i].size());
  Handle type = fixed_string_type(width);
  hsize_t n = values.size();
  Handle space(H5Screate_simple(1, &n, nullptr));
  if (exists(loc, path)) H5Ldelete(loc, path.c_str(), H5P_DEFAULT);
  Handle lcpl(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(lcpl, 1);
  Handle ds(check(H5Dcreate2(loc, path.c_str(), type, space, lcpl, H5P_DEFAULT, H5P_DEFAULT), "H5Dcreate2", what));
  if (n > 0) check(H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), "H5Dwrite", what);
}

std::vector<std::string> read_strings(hid_t loc, const std::string& path) {
  const std::string what = name_of(loc) + ":" + path;
  Handle ds = open_dataset(loc, path);
  Handle ftype(H5Dget_type(ds));
  if (H5Tget_class(ftype) != H5T_STRING) throw InputError(what + ": not a string dataset");
  Handle space(H5Dget_space(ds));
  hssize_t n = H5Sget_simple_extent_npoints(space);
  std::vector<std::string> out;
  if (H5Tis_variable_str(ftype) > 0) {
    std::vector<char*> ptrs(static_cast<std::size_t>(n), nullptr);
    Handle mtype(H5Tcopy(H5T_C_S1));
    H5Tset_size(mtype, H5T_VARIABLE);
    check(H5Dread(ds, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()), "H5Dread", what);
    for (char* p : ptrs) out.emplace_back(p ? p : "");
    H5Dvlen_reclaim(mtype, space, H5P_DEFAULT, ptrs.data());
    return out;
  }
  std::size_t width = H5Tget_size(ftype);
  std::vector<char> buf(static_cast<std::size_t>(n) * width + 1, '\0');
  Handle mtype = fixed_string_type(width);
  if (n > 0) check(H5Dread(ds, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), "H5Dread", what);
  for (hssize_t i = 0; i < n; ++i) {
    const char* p = &buf[static_cast<std::size_t>(i) * width];
    out.emplace_back(p, strnlen(p, width));
  }
  return out;
}

namespace {
void replace_attr(hid_t obj, const std::string& name) {
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
}
template <class T>
void set_numeric_attr(hid_t obj, const std::string& name, const T* values, hsize_t n) {
  replace_attr(obj, name);
  Handle space(n == 1 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr));
  Handle attr(check(H5Acreate2(obj, name.c_str(), native_type<T>(), space, H5P_DEFAULT, H5P_DEFAULT), "H5Acreate2",
                    name_of(obj) + "@" + name));
  check(H5Awrite(attr, native_type<T>(), values), "H5Awrite", name_of(obj) + "@" + name);
}
Handle open_attr(hid_t obj, const std::string& name) {
  if (H5Aexists(obj, name.c_str()) <= 0) throw InputError(name_of(obj) + ": missing attribute '" + name + "'");
  return Handle(check(H5Aopen(obj, name.c_str(), H5P_DEFAULT), "H5Aopen", name_of(obj) + "@" + name));
}
}  // namespace

void set_attr(hid_t obj, const std::string& name, const std::string& value) {
  replace_attr(obj, name);
  Handle type = fixed_string_type(value.size());
  Handle space(H5Screate(H5S_SCALAR));
  Handle attr(check(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), "H5Acreate2",
                    name_of(obj) + "@" + name));
  std::string padded = value.empty() ? std::string(1, '\0') : value;
  check(H5Awrite(attr, type, padded.data()), "H5Awrite", name_of(obj) + "@" + name);
}
void set_attr(hid_t obj, const std::string& name, double value) { set_numeric_attr(obj, name, &value, 1); }
void set_attr(hid_t obj, const std::string& name, std::int64_t value) { set_numeric_attr(obj, name, &value, 1); }
void set_attr(hid_t obj, const std::string& name, const std::vector<double>& values) {
  set_numeric_attr(obj, name, values.data(), values.size());
}
void set_attr_uint64(hid_t obj, const std::string& name, std::uint64_t value) {
  set_numeric_attr(obj, name, &value, 1);
}

bool has_attr(hid_t obj, const std::string& name) { return H5Aexists(obj, name.c_str()) > 0; }

std::string get_attr_string(hid_t obj, const std::string& name) {
  Handle attr = open_attr(obj, name);
  Handle ftype(H5Aget_type(attr));
  const std::string what = name_of(obj) + "@" + name;
  if (H5Tget_class(ftype) != H5T_STRING) throw InputError(what + ": not a string attribute");
  if (H5Tis_variable_str(ftype) > 0) {
    char* p = nullptr;
    Handle mtype(H5Tcopy(H5T_C_S1));
    H5Tset_size(mtype, H5T_VARIABLE);
    check(H5Aread(attr, mtype, &p), "H5Aread", what);
    std::string s = p ? p : "";
    H5free_memory(p);
    return s;
  }
  std::size_t width = H5Tget_size(ftype);
  std::vector<char> buf(width + 1, '\0');
  Handle mtype = fixed_string_type(width);
  check(H5Aread(attr, mtype, buf.data()), "H5Aread", what);
  return std::string(buf.data(), strnlen(buf.data(), width));
}

double get_attr_double(hid_t obj, const std::string& name) {
  Handle attr = open_attr(obj, name);
  double v = 0;
  check(H5Aread(attr, H5T_NATIVE_DOUBLE, &v), "H5Aread", name_of(obj) + "@" + name);
  return v;
}

std::int64_t get_attr_int(hid_t obj, const std::string& name) {
  Handle attr = open_attr(obj, name);
  std::int64_t v = 0;
  check(H5Aread(attr, H5T_NATIVE_INT64, &v), "H5Aread", name_of(obj) + "@" + name);
  return v;
}

std::uint64_t get_attr_uint64(hid_t obj, const std::string& name) {
  Handle attr = open_attr(obj, name);
  Handle ftype(H5Aget_type(attr));
  const std::string what = name_of(obj) + "@" + name;
  if (H5Tget_class(ftype) != H5T_INTEGER) throw InputError(what + ": not an integer attribute");
  if (H5Tget_sign(ftype) == H5T_SGN_2) {
    std::int64_t v = 0;
    check(H5Aread(attr, H5T_NATIVE_INT64, &v), "H5Aread", what);
    return static_cast<std::uint64_t>(v);
  }
  std::uint64_t v = 0;
  check(H5Aread(attr, H5T_NATIVE_UINT64, &v), "H5Aread", what);
  return v;
}

std::vector<double> get_attr_doubles(hid_t obj, const std::string& name) {
  Handle attr = open_attr(obj, name);
  Handle space(H5Aget_space(attr));
  hssize_t n = H5Sget_simple_extent_npoints(space);
  std::vector<double> v(static_cast<std::size_t>(n));
  check(H5Aread(attr, H5T_NATIVE_DOUBLE, v.data()), "H5Aread", name_of(obj) + "@" + name);
  return v;
}

}  // namespace photoinj::h5
