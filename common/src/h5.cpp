// SPDX-License-Identifier: GPL-3.0-or-later
#include "photoinj/common/h5.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>

#include "photoinj/common/error.hpp"
#include "photoinj/common/output.hpp"

namespace photoinj::h5 {

namespace {
// HDF5 prints its error stack to stderr by default; photoinj reports errors itself. And HDF5 1.10's exit handler
// (H5_term_library) crashes in H5F__close_cb on a file whose H5Fclose failed (a full disk): photoinj closes every
// file itself, checked, so the handler is not registered (H5dont_atexit must come before any other HDF5 call).
struct SilenceHdf5 {
  SilenceHdf5() {
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
};
const SilenceHdf5 silence_hdf5;
}  // namespace

namespace {
herr_t close_id(hid_t id, H5I_type_t type, const char** function) {
  switch (type) {
    case H5I_FILE: *function = "H5Fclose"; return H5Fclose(id);
    case H5I_GROUP: *function = "H5Gclose"; return H5Gclose(id);
    case H5I_DATASET: *function = "H5Dclose"; return H5Dclose(id);
    case H5I_DATASPACE: *function = "H5Sclose"; return H5Sclose(id);
    case H5I_DATATYPE: *function = "H5Tclose"; return H5Tclose(id);
    case H5I_ATTR: *function = "H5Aclose"; return H5Aclose(id);
    case H5I_GENPROP_LST: *function = "H5Pclose"; return H5Pclose(id);
    default: *function = "H5Iget_type"; return -1;
  }
}

// ": No space left on device" when the last failure looks like the file system's (HDF5 keeps errno from the
// failed write(2)); "" otherwise.
std::string errno_reason() {
  const int e = errno;
  if (e == ENOSPC || e == EDQUOT || e == EIO || e == EFBIG || e == EROFS || e == EACCES || e == EPERM)
    return std::string(": ") + std::strerror(e);
  return "";
}

[[noreturn]] void fail_write(const char* function, const std::string& what) {
  throw Error(what + ": HDF5 " + function + " failed" + errno_reason());
}

herr_t check_read_status(herr_t status, const char* function, const std::string& what) {
  return static_cast<herr_t>(check_read(status, function, what));
}
}  // namespace

hid_t check_read(hid_t status, const char* function, const std::string& what) {
  if (status < 0) throw InputError(what + ": cannot be read (HDF5 " + function + " failed; a damaged file?)");
  return status;
}

void Handle::reset() noexcept {
  if (id_ < 0) return;
  const char* function = nullptr;
  close_id(id_, H5Iget_type(id_), &function);
  id_ = H5I_INVALID_HID;
}

void Handle::close(const std::string& what) {
  if (id_ < 0) return;
  const H5I_type_t type = H5Iget_type(id_);
  const std::string name = what.empty() ? name_of(id_) : what;
  errno = 0;
  const bool injected = type != H5I_DATASPACE && type != H5I_DATATYPE && type != H5I_GENPROP_LST &&
                        test_hooks::write_step("close " + name);
  const int injected_errno = errno;
  const char* function = nullptr;
  const herr_t rc = close_id(id_, type, &function);
  id_ = H5I_INVALID_HID;  // released or not, never closed twice
  if (injected) errno = injected_errno;
  if (rc < 0 || injected) fail_write(function, name);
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
  if (status < 0) fail_write(function, what);
  return status;
}

Handle create_file(const std::string& path) {
  errno = 0;
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS));
  if (!fapl.valid() || H5Pset_fclose_degree(fapl, H5F_CLOSE_SEMI) < 0) fail_write("H5Pset_fclose_degree", path);
  hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
  if (f < 0) throw InputError(path + ": cannot create HDF5 file (is the directory writable?)" + errno_reason());
  return Handle(f);
}

Handle open_file(const std::string& path, bool writable) {
  if (H5Fis_hdf5(path.c_str()) <= 0) throw InputError(path + ": not a readable HDF5 file");
  hid_t f = H5Fopen(path.c_str(), writable ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) throw InputError(path + ": cannot open HDF5 file");
  return Handle(f);
}

void flush(hid_t file) {
  errno = 0;
  if (test_hooks::write_step("H5Fflush " + name_of(file))) fail_write("H5Fflush", name_of(file));
  check(H5Fflush(file, H5F_SCOPE_GLOBAL), "H5Fflush", name_of(file));
}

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
  if (exists(loc, path))
    return Handle(
        check_read(H5Gopen2(loc, path.c_str(), H5P_DEFAULT), "H5Gopen2 (is it a group?)", name_of(loc) + ":" + path));
  if (!create) throw InputError(name_of(loc) + ": missing group '" + path + "'");
  Handle lcpl(H5Pcreate(H5P_LINK_CREATE));
  H5Pset_create_intermediate_group(lcpl, 1);
  return Handle(check(H5Gcreate2(loc, path.c_str(), lcpl, H5P_DEFAULT, H5P_DEFAULT), "H5Gcreate2", path));
}

Handle open_dataset(hid_t loc, const std::string& path) {
  if (!exists(loc, path)) throw InputError(name_of(loc) + ": missing dataset '" + path + "'");
  return Handle(
      check_read(H5Dopen2(loc, path.c_str(), H5P_DEFAULT), "H5Dopen2 (is it a dataset?)", name_of(loc) + ":" + path));
}

namespace {
std::vector<hsize_t> shape_of(hid_t ds, const std::string& what) {
  Handle space(check_read(H5Dget_space(ds), "H5Dget_space", what));
  const int rank = H5Sget_simple_extent_ndims(space);
  check_read(rank, "H5Sget_simple_extent_ndims", what);
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0) check_read(H5Sget_simple_extent_dims(space, dims.data(), nullptr), "H5Sget_simple_extent_dims", what);
  return dims;
}
std::string shape_text(const std::vector<hsize_t>& dims) {
  std::string s = "[";
  for (std::size_t i = 0; i < dims.size(); ++i) s += (i ? ", " : "") + std::to_string(dims[i]);
  return s + "]";
}
void check_read_size(const std::vector<hsize_t>& dims, std::size_t element_bytes, const std::string& what) {
  const hsize_t n = elements(dims);
  if (n > max_read_bytes / std::max<std::size_t>(element_bytes, 1))
    throw InputError(what + ": a dataset of shape " + shape_text(dims) + " is larger than the " +
                     std::to_string(max_read_bytes >> 20) + " MiB photoinj reads at once (refusing to allocate it)");
}
}  // namespace

hsize_t elements(const std::vector<hsize_t>& dims) {
  hsize_t total = 1;
  for (hsize_t d : dims) {
    if (d != 0 && total > std::numeric_limits<hsize_t>::max() / d) return std::numeric_limits<hsize_t>::max();
    total *= d;
  }
  return total;
}

std::vector<hsize_t> shape(hid_t loc, const std::string& path) {
  Handle ds = open_dataset(loc, path);
  return shape_of(ds, name_of(loc) + ":" + path);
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

namespace {
// A dataset write, checked, with the test hook (output.hpp) in front of it.
void checked_write(hid_t ds, hid_t type, hid_t mem_space, hid_t file_space, const void* data, const std::string& what) {
  errno = 0;
  if (test_hooks::write_step("H5Dwrite " + what)) fail_write("H5Dwrite", what);
  check(H5Dwrite(ds, type, mem_space, file_space, H5P_DEFAULT, data), "H5Dwrite", what);
}
Handle intermediate_groups() {
  Handle lcpl(H5Pcreate(H5P_LINK_CREATE));
  if (!lcpl.valid() || H5Pset_create_intermediate_group(lcpl, 1) < 0)
    throw Error("HDF5 H5Pset_create_intermediate_group failed");
  return lcpl;
}
}  // namespace

template <class T>
void write(hid_t loc, const std::string& path, const T* data, const std::vector<hsize_t>& dims) {
  const std::string what = name_of(loc) + ":" + path;
  Handle space(check(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), "H5Screate_simple", what));
  if (exists(loc, path)) check(H5Ldelete(loc, path.c_str(), H5P_DEFAULT), "H5Ldelete", what);
  Handle lcpl = intermediate_groups();
  Handle ds(check(H5Dcreate2(loc, path.c_str(), native_type<T>(), space, lcpl, H5P_DEFAULT, H5P_DEFAULT), "H5Dcreate2",
                  what));
  if (elements(dims) > 0) checked_write(ds, native_type<T>(), H5S_ALL, H5S_ALL, data, what);
  ds.close(what);
}

template <class T>
void write_compressed(hid_t loc, const std::string& path, const T* data, const std::vector<hsize_t>& dims,
                      const std::vector<hsize_t>& chunk) {
  const std::string what = name_of(loc) + ":" + path;
  // Without the deflate filter in this HDF5 (it is optional at HDF5's build) the data are written plain.
  if (elements(dims) == 0 || chunk.size() != dims.size() || H5Zfilter_avail(H5Z_FILTER_DEFLATE) <= 0) {
    write(loc, path, data, dims);
    return;
  }
  std::vector<hsize_t> c = chunk;
  for (std::size_t i = 0; i < c.size(); ++i) c[i] = std::max<hsize_t>(1, std::min(c[i], dims[i]));
  Handle space(check(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), "H5Screate_simple", what));
  if (exists(loc, path)) check(H5Ldelete(loc, path.c_str(), H5P_DEFAULT), "H5Ldelete", what);
  Handle lcpl = intermediate_groups();
  Handle dcpl(check(H5Pcreate(H5P_DATASET_CREATE), "H5Pcreate", what));
  check(H5Pset_chunk(dcpl, static_cast<int>(c.size()), c.data()), "H5Pset_chunk", what);
  check(H5Pset_shuffle(dcpl), "H5Pset_shuffle", what);
  check(H5Pset_deflate(dcpl, 4), "H5Pset_deflate", what);
  Handle ds(check(H5Dcreate2(loc, path.c_str(), native_type<T>(), space, lcpl, dcpl, H5P_DEFAULT), "H5Dcreate2", what));
  checked_write(ds, native_type<T>(), H5S_ALL, H5S_ALL, data, what);
  ds.close(what);
}

template <class T>
void write_range(hid_t loc, const std::string& path, hsize_t offset, const T* data, hsize_t count) {
  const std::string what = name_of(loc) + ":" + path;
  Handle ds = open_dataset(loc, path);
  Handle file_space(check(H5Dget_space(ds), "H5Dget_space", what));
  check(H5Sselect_hyperslab(file_space, H5S_SELECT_SET, &offset, nullptr, &count, nullptr), "H5Sselect_hyperslab",
        what);
  Handle mem_space(check(H5Screate_simple(1, &count, nullptr), "H5Screate_simple", what));
  checked_write(ds, native_type<T>(), mem_space, file_space, data, what);
  ds.close(what);
}

template <class T>
std::vector<T> read(hid_t loc, const std::string& path, std::vector<hsize_t>* dims) {
  const std::string what = name_of(loc) + ":" + path;
  Handle ds = open_dataset(loc, path);
  const std::vector<hsize_t> d = shape_of(ds, what);
  check_read_size(d, sizeof(T), what);
  const hsize_t total = elements(d);
  std::vector<T> out(static_cast<std::size_t>(total));
  if (total > 0) check_read(H5Dread(ds, native_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()), "H5Dread", what);
  if (dims) *dims = d;
  return out;
}

#define PHOTOINJ_H5_INSTANTIATE(T)                                                                    \
  template void write<T>(hid_t, const std::string&, const T*, const std::vector<hsize_t>&);           \
  template void write_compressed<T>(hid_t, const std::string&, const T*, const std::vector<hsize_t>&, \
                                    const std::vector<hsize_t>&);                                     \
  template void write_range<T>(hid_t, const std::string&, hsize_t, const T*, hsize_t);                \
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
  Handle space(check(H5Screate_simple(1, &n, nullptr), "H5Screate_simple", what));
  if (exists(loc, path)) check(H5Ldelete(loc, path.c_str(), H5P_DEFAULT), "H5Ldelete", what);
  Handle lcpl = intermediate_groups();
  Handle ds(check(H5Dcreate2(loc, path.c_str(), type, space, lcpl, H5P_DEFAULT, H5P_DEFAULT), "H5Dcreate2", what));
  if (n > 0) checked_write(ds, type, H5S_ALL, H5S_ALL, buf.data(), what);
  ds.close(what);
}

std::vector<std::string> read_strings(hid_t loc, const std::string& path) {
  const std::string what = name_of(loc) + ":" + path;
  Handle ds = open_dataset(loc, path);
  Handle ftype(check_read(H5Dget_type(ds), "H5Dget_type", what));
  if (H5Tget_class(ftype) != H5T_STRING) throw InputError(what + ": not a string dataset");
  const std::vector<hsize_t> dims = shape_of(ds, what);
  Handle space(check_read(H5Dget_space(ds), "H5Dget_space", what));
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  check_read(static_cast<hid_t>(n), "H5Sget_simple_extent_npoints", what);
  std::vector<std::string> out;
  if (H5Tis_variable_str(ftype) > 0) {
    check_read_size(dims, sizeof(char*), what);
    std::vector<char*> ptrs(static_cast<std::size_t>(n), nullptr);
    Handle mtype(H5Tcopy(H5T_C_S1));
    H5Tset_size(mtype, H5T_VARIABLE);
    check_read(H5Dread(ds, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data()), "H5Dread", what);
    for (char* p : ptrs) out.emplace_back(p ? p : "");
    H5Dvlen_reclaim(mtype, space, H5P_DEFAULT, ptrs.data());
    return out;
  }
  const std::size_t width = H5Tget_size(ftype);
  if (width == 0) throw InputError(what + ": a string type of size 0");
  check_read_size(dims, width, what);
  std::vector<char> buf(static_cast<std::size_t>(n) * width + 1, '\0');
  Handle mtype = fixed_string_type(width);
  if (n > 0) check_read(H5Dread(ds, mtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), "H5Dread", what);
  for (hssize_t i = 0; i < n; ++i) {
    const char* p = &buf[static_cast<std::size_t>(i) * width];
    out.emplace_back(p, strnlen(p, width));
  }
  return out;
}

namespace {
void replace_attr(hid_t obj, const std::string& name) {
  if (H5Aexists(obj, name.c_str()) > 0) check(H5Adelete(obj, name.c_str()), "H5Adelete", name_of(obj) + "@" + name);
}
void checked_attr_write(hid_t attr, hid_t type, const void* data, const std::string& what) {
  errno = 0;
  if (test_hooks::write_step("H5Awrite " + what)) fail_write("H5Awrite", what);
  check(H5Awrite(attr, type, data), "H5Awrite", what);
}
template <class T>
void set_numeric_attr(hid_t obj, const std::string& name, const T* values, hsize_t n, bool array = false) {
  const std::string what = name_of(obj) + "@" + name;
  replace_attr(obj, name);
  Handle space(check(n == 1 && !array ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &n, nullptr), "H5Screate", what));
  Handle attr(
      check(H5Acreate2(obj, name.c_str(), native_type<T>(), space, H5P_DEFAULT, H5P_DEFAULT), "H5Acreate2", what));
  checked_attr_write(attr, native_type<T>(), values, what);
  attr.close(what);
}
Handle open_attr(hid_t obj, const std::string& name) {
  if (H5Aexists(obj, name.c_str()) <= 0) throw InputError(name_of(obj) + ": missing attribute '" + name + "'");
  return Handle(check_read(H5Aopen(obj, name.c_str(), H5P_DEFAULT), "H5Aopen", name_of(obj) + "@" + name));
}
}  // namespace

void set_attr(hid_t obj, const std::string& name, const std::string& value) {
  const std::string what = name_of(obj) + "@" + name;
  replace_attr(obj, name);
  Handle type = fixed_string_type(value.size());
  Handle space(check(H5Screate(H5S_SCALAR), "H5Screate", what));
  Handle attr(check(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), "H5Acreate2", what));
  std::string padded = value.empty() ? std::string(1, '\0') : value;
  checked_attr_write(attr, type, padded.data(), what);
  attr.close(what);
}
void set_attr(hid_t obj, const std::string& name, double value) { set_numeric_attr(obj, name, &value, 1); }
void set_attr(hid_t obj, const std::string& name, std::int64_t value) { set_numeric_attr(obj, name, &value, 1); }
void set_attr(hid_t obj, const std::string& name, const std::vector<double>& values) {
  set_numeric_attr(obj, name, values.data(), values.size());
}
void set_attr_uint64(hid_t obj, const std::string& name, std::uint64_t value) {
  set_numeric_attr(obj, name, &value, 1);
}
void set_attr_uint64s(hid_t obj, const std::string& name, const std::vector<std::uint64_t>& values) {
  set_numeric_attr(obj, name, values.data(), values.size(), /*array=*/true);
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
    check_read_status(H5Aread(attr, mtype, &p), "H5Aread", what);
    std::string s = p ? p : "";
    H5free_memory(p);
    return s;
  }
  std::size_t width = H5Tget_size(ftype);
  if (width == 0) throw InputError(what + ": a string type of size 0");
  {
    Handle space(check_read(H5Aget_space(attr), "H5Aget_space", what));
    if (H5Sget_simple_extent_npoints(space) != 1) throw InputError(what + ": not a single string");
  }
  std::vector<char> buf(width + 1, '\0');
  Handle mtype = fixed_string_type(width);
  check_read_status(H5Aread(attr, mtype, buf.data()), "H5Aread", what);
  return std::string(buf.data(), strnlen(buf.data(), width));
}

namespace {
// One numeric value: the attribute must be a number (integer or float) holding exactly one element.
template <class T>
T read_scalar_attr(hid_t obj, const std::string& name, hid_t mem_type) {
  Handle attr = open_attr(obj, name);
  const std::string what = name_of(obj) + "@" + name;
  Handle ftype(check_read(H5Aget_type(attr), "H5Aget_type", what));
  const H5T_class_t c = H5Tget_class(ftype);
  if (c != H5T_INTEGER && c != H5T_FLOAT) throw InputError(what + ": not a numeric attribute");
  Handle space(check_read(H5Aget_space(attr), "H5Aget_space", what));
  if (H5Sget_simple_extent_npoints(space) != 1) throw InputError(what + ": not a single number");
  T v{};
  check_read_status(H5Aread(attr, mem_type, &v), "H5Aread", what);
  return v;
}
}  // namespace

double get_attr_double(hid_t obj, const std::string& name) {
  return read_scalar_attr<double>(obj, name, H5T_NATIVE_DOUBLE);
}

std::int64_t get_attr_int(hid_t obj, const std::string& name) {
  return read_scalar_attr<std::int64_t>(obj, name, H5T_NATIVE_INT64);
}

std::uint64_t get_attr_uint64(hid_t obj, const std::string& name) {
  Handle attr = open_attr(obj, name);
  Handle ftype(H5Aget_type(attr));
  const std::string what = name_of(obj) + "@" + name;
  if (H5Tget_class(ftype) != H5T_INTEGER) throw InputError(what + ": not an integer attribute");
  {
    Handle space(check_read(H5Aget_space(attr), "H5Aget_space", what));
    if (H5Sget_simple_extent_npoints(space) != 1) throw InputError(what + ": not a single number");
  }
  if (H5Tget_sign(ftype) == H5T_SGN_2) {
    std::int64_t v = 0;
    check_read_status(H5Aread(attr, H5T_NATIVE_INT64, &v), "H5Aread", what);
    return static_cast<std::uint64_t>(v);
  }
  std::uint64_t v = 0;
  check_read_status(H5Aread(attr, H5T_NATIVE_UINT64, &v), "H5Aread", what);
  return v;
}

std::vector<double> get_attr_doubles(hid_t obj, const std::string& name) {
  Handle attr = open_attr(obj, name);
  const std::string what = name_of(obj) + "@" + name;
  Handle ftype(check_read(H5Aget_type(attr), "H5Aget_type", what));
  const H5T_class_t c = H5Tget_class(ftype);
  if (c != H5T_INTEGER && c != H5T_FLOAT) throw InputError(what + ": not a numeric attribute");
  Handle space(check_read(H5Aget_space(attr), "H5Aget_space", what));
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  if (n < 0 || static_cast<std::size_t>(n) > max_read_bytes / sizeof(double))
    throw InputError(what + ": cannot be read (bad size)");
  std::vector<double> v(static_cast<std::size_t>(n));
  if (n > 0) check_read_status(H5Aread(attr, H5T_NATIVE_DOUBLE, v.data()), "H5Aread", what);
  return v;
}

}  // namespace photoinj::h5
