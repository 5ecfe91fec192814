#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// A thin RAII layer over the HDF5 C API, shared by every file photoinj writes (datasets, particle files, models).
// Strings are written fixed-length (ASCII, null-padded) because h5py and openPMD-beamphysics read those plainly.
// Every failure throws photoinj::Error naming the file/object and the HDF5 function (InputError when reading a file
// the user gave). Every write is checked, closes included: a writer ends with an explicit, checked close() of what
// it created (the destructor only closes, unchecked, what an exception left open), so that a full disk is an error
// and never a silently truncated file. Reads are bounded: a dataset is sized from its dataspace before anything
// is allocated (max_read_bytes).

#include <hdf5.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace photoinj::h5 {

/// Owns one hid_t; closes it with the right H5*close.
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
    }
    return *this;
  }
  ~Handle() { reset(); }
  hid_t get() const { return id_; }
  operator hid_t() const { return id_; }  // NOLINT: used directly with the C API
  bool valid() const { return id_ >= 0; }
  /// Closes without checking (the destructor's fallback, after an exception).
  void reset() noexcept;
  /// Closes with the right H5*close and checks it: a file's close writes its metadata, so on a full disk it is
  /// the call that fails. Throws Error naming `what` (default: the object's name) and the function.
  void close(const std::string& what = "");

 private:
  hid_t id_ = H5I_INVALID_HID;
};

/// Throws photoinj::Error("<what>: <function> failed") if `status` < 0 (a write; a full disk adds strerror).
hid_t check(hid_t status, const char* function, const std::string& what);
/// The same for reading a file the user gave: InputError("<what>: cannot be read (...)").
hid_t check_read(hid_t status, const char* function, const std::string& what);

/// Creates (truncating) or opens an HDF5 file. A created file refuses to close while an object in it is still open
/// (H5F_CLOSE_SEMI), so that its close() is the real one.
Handle create_file(const std::string& path);
Handle open_file(const std::string& path, bool writable = false);
/// Flushes a file's buffers to disk (H5Fflush, global scope): what has been written survives a kill.
void flush(hid_t file);

bool exists(hid_t loc, const std::string& path);
/// Opens a group, creating it and its parents when `create`.
Handle group(hid_t loc, const std::string& path, bool create = true);
Handle open_dataset(hid_t loc, const std::string& path);

/// Shape of a dataset.
std::vector<hsize_t> shape(hid_t loc, const std::string& path);
/// Elements of a shape (saturating at the largest hsize_t instead of overflowing).
hsize_t elements(const std::vector<hsize_t>& dims);

/// The most bytes one read() or read_strings() allocates (1 GiB): a dataset's dataspace is read first and a larger
/// one is an InputError naming the file, the object, its shape and this limit (a tiny file can declare a huge,
/// never written, chunked dataset).
inline constexpr std::size_t max_read_bytes = std::size_t{1} << 30;

template <class T>
hid_t native_type();

/// Writes a dataset of `dims` (row-major) from `data`; parent groups are created. `chunked` makes a chunked,
/// resizable-free dataset that can be overwritten in place later with write_elements.
template <class T>
void write(hid_t loc, const std::string& path, const T* data, const std::vector<hsize_t>& dims);
template <class T>
void write(hid_t loc, const std::string& path, const std::vector<T>& data) {
  write(loc, path, data.data(), {static_cast<hsize_t>(data.size())});
}
/// The same, chunked by `chunk` (clipped to dims) with the shuffle and deflate (zlib level 4) filters, which h5py
/// and every HDF5 reader decode transparently; plain when this HDF5 lacks deflate. For large, compressible arrays
/// (a dataset's images).
template <class T>
void write_compressed(hid_t loc, const std::string& path, const T* data, const std::vector<hsize_t>& dims,
                      const std::vector<hsize_t>& chunk);
/// Overwrites elements [offset, offset+count) of an existing 1-D dataset.
template <class T>
void write_range(hid_t loc, const std::string& path, hsize_t offset, const T* data, hsize_t count);
/// Reads a whole dataset (any rank) into a flat row-major vector; `dims` receives its shape.
template <class T>
std::vector<T> read(hid_t loc, const std::string& path, std::vector<hsize_t>* dims = nullptr);

/// Fixed-length string datasets and attributes.
void write_strings(hid_t loc, const std::string& path, const std::vector<std::string>& values);
std::vector<std::string> read_strings(hid_t loc, const std::string& path);
void set_attr(hid_t obj, const std::string& name, const std::string& value);
void set_attr(hid_t obj, const std::string& name, double value);
void set_attr(hid_t obj, const std::string& name, std::int64_t value);
/// An unsigned 64-bit attribute (seeds: h5py reads it as numpy.uint64).
void set_attr_uint64(hid_t obj, const std::string& name, std::uint64_t value);
void set_attr(hid_t obj, const std::string& name, const std::vector<double>& values);
/// An array of unsigned 64-bit integers, a 1-D attribute even of one element (an openPMD constant component's
/// `shape`).
void set_attr_uint64s(hid_t obj, const std::string& name, const std::vector<std::uint64_t>& values);
bool has_attr(hid_t obj, const std::string& name);
std::string get_attr_string(hid_t obj, const std::string& name);
double get_attr_double(hid_t obj, const std::string& name);
std::int64_t get_attr_int(hid_t obj, const std::string& name);
/// An unsigned 64-bit attribute; one stored as a signed integer is taken by its bit pattern (files that kept a
/// uint64 seed as int64).
std::uint64_t get_attr_uint64(hid_t obj, const std::string& name);
std::vector<double> get_attr_doubles(hid_t obj, const std::string& name);

/// Name of a file/object for error messages.
std::string name_of(hid_t obj);

}  // namespace photoinj::h5
