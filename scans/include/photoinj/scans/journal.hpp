#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// The journal: an append-only text file beside a dataset (DATA.h5.journal) with one line per finished point,
// written with a single write(2) and fdatasync'd before the point counts as done. Every line carries an FNV-1a
// checksum, so a line torn by a kill (or by a power loss) is recognised and dropped: the point is simply run again.
// Values are stored as the hexadecimal bit patterns of the doubles, so a resumed dataset is bit-identical.
//
//   line 1:  photoinj-journal 1 <fnv64 of the resolved config, hex> <shard or -> #<checksum>
//   then:    P <index> <status> <wall_s bits> <crest bits> <n> <n value bits...> <error, %-encoded, or -> #<checksum>

#include <cstdint>
#include <string>
#include <vector>

#include "photoinj/scans/dataset.hpp"

namespace photoinj::scans {

/// FNV-1a, 64 bit (Fowler, Noll, Vo): the journal's line checksum and its config fingerprint.
std::uint64_t fnv1a64(const std::string& text);

/// One journal line (with its trailing newline) for a record, and back. parse_record returns false for anything
/// that is not a complete, intact record line.
std::string format_record(const PointRecord& record);
bool parse_record(const std::string& line, PointRecord& record);

/// An exclusive advisory lock (flock) on a dataset's journal path, held for a whole scan so that two scans cannot
/// write one dataset at once. The file is created if missing; `truncate` empties it (a fresh scan). A file system
/// without flock support is tolerated (no lock); a lock held by another process is an InputError naming the file.
class JournalLock {
 public:
  JournalLock(const std::string& journal_path, bool truncate);
  ~JournalLock();
  JournalLock(JournalLock&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }
  /// Empties the journal (a fresh scan, once its first dataset is written).
  void truncate();
  JournalLock& operator=(JournalLock&& o) noexcept;
  JournalLock(const JournalLock&) = delete;
  JournalLock& operator=(const JournalLock&) = delete;

 private:
  int fd_ = -1;
};

class Journal {
 public:
  /// The journal of dataset `dataset_path` (DATA.h5 -> DATA.h5.journal).
  static std::string path_for(const std::string& dataset_path);

  /// Reads an existing journal and returns its intact records (in file order). If the header does not match
  /// (another config or shard) throws InputError naming the file. A torn tail is cut off the file so that appending
  /// resumes on a line boundary. Returns {} when the file does not exist.
  static std::vector<PointRecord> recover(const std::string& path, const std::string& config_text,
                                          const std::string& shard);

  /// Opens for appending; writes the header when the file is new or empty.
  Journal(const std::string& path, const std::string& config_text, const std::string& shard);
  ~Journal();
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;

  /// Appends one record line and fdatasyncs it: once append returns, the point survives any kill.
  void append(const PointRecord& record);
  /// Appends an already formatted line (records received from other MPI ranks).
  void append_line(const std::string& line);
  /// Closes and deletes the journal (the dataset then holds everything).
  void remove();

  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace photoinj::scans
