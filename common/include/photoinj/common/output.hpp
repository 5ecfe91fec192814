#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// Every file photoinj writes goes through here (docs/formats.md, "Outputs and limits"):
//   - an output that names an input of the same command (after resolving links, `..` and hard links) is refused
//     before any work (refuse_overwriting_inputs);
//   - an output is written whole to a temporary file in the target's folder, fsync'd, checked, renamed over the
//     target and the folder fsync'd (AtomicOutput, write_atomically), so that a failed or killed write leaves the
//     previous file as it was;
//   - only a regular file is ever replaced (never a device, a directory or a socket), through a symbolic link the
//     file it points to;
//   - the temporary is named TARGET.photoinj-tmp-<pid>-<n><ext of TARGET>: only names of exactly that form, of a
//     process that no longer runs, are ever removed as stale (never another file beside the target).

#include <cstddef>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace photoinj {

/// A path with the option or key that named it ("--out", "--data", "lasers[0]"), for error messages.
struct NamedPath {
  std::string flag;
  std::string path;
};

/// Checks, before any work, that `out.path` can be written as an output: its folder exists and, if the path
/// exists (through symbolic links), it is a regular file. InputError "FLAG PATH: reason" otherwise.
void check_output_path(const NamedPath& out);

/// True when `a` and `b` name the same file: equal after std::filesystem::weakly_canonical (links and `..`
/// resolved), or the same inode (hard links).
bool same_file(const std::string& a, const std::string& b);

/// Refuses (InputError "FLAG PATH: is also INPUT_FLAG; refusing to overwrite an input") an output that names any of
/// `inputs`; also runs check_output_path. Call it before any work. Empty paths are skipped.
void refuse_overwriting_inputs(const NamedPath& out, const std::vector<NamedPath>& inputs);

/// The temporary file name AtomicOutput uses for `target` in this process (the n-th one it makes).
std::string temporary_name(const std::string& target, std::size_t n);
/// True when `name` (a file name, no folder) is a temporary of `target_name` written by some photoinj process:
/// exactly `<target_name>.photoinj-tmp-<digits>-<digits><ext>`. `pid` receives the writer's process id.
bool is_temporary_of(const std::string& name, const std::string& target_name, long* pid = nullptr);
/// Removes the temporaries of `target` left by photoinj processes that no longer run (killed mid-write); never
/// any other file. Returns how many were removed.
std::size_t remove_stale_temporaries(const std::string& target);

/// One output file written atomically. Construct (checks the target, removes stale temporaries of it), write the
/// whole file to temp_path(), then commit(): the temporary is fsync'd and renamed over the target, then the folder
/// is fsync'd. Destroyed without commit() (an exception while writing) it removes its temporary and leaves the
/// target as it was.
class AtomicOutput {
 public:
  explicit AtomicOutput(const std::string& target, const std::string& flag = "");
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;

  /// Where to write: in the target's folder, with the target's extension (so that OpenCV picks the same format).
  const std::string& temp_path() const { return temp_; }
  /// The file that will be replaced (a symbolic link resolved).
  const std::string& target() const { return target_; }
  /// fsync, rename over the target, fsync the folder. Throws Error naming the target when any step fails (the
  /// temporary is then removed and the target left as it was, unless the rename itself succeeded).
  void commit();

 private:
  std::string given_, flag_, target_, temp_;
  bool committed_ = false;
};

/// AtomicOutput around `writer(temp_path)`: anything `writer` throws is rethrown (same photoinj error type) as one
/// line "TARGET: cannot write the file (REASON); TARGET is left as it was".
void write_atomically(const std::string& target, const std::function<void(const std::string& temp_path)>& writer,
                      const std::string& flag = "");
/// A text file, written with checked writes and a checked close, atomically.
void write_text_atomically(const std::string& target, std::string_view text, const std::string& flag = "");

/// Writes `text` to `path` (created or truncated) with checked write(2) calls, fsync and close; throws Error naming
/// the path and strerror on any failure.
void write_text_file(const std::string& path, std::string_view text);

/// Bytes of physical memory of this machine (sysconf), 0 when unknown: the bound of the memory estimates.
std::size_t physical_memory_bytes();
/// "1.5 GB" style text for a byte count.
std::string format_bytes(double bytes);

namespace test_hooks {
/// Test hooks (documented in docs/formats.md, "Outputs and limits"; never set in production):
///   PHOTOINJ_TEST_TRACE_WRITES=1  every write step (HDF5 dataset/attribute writes and closes, the steps of an
///                                 AtomicOutput) prints "photoinj-test: write N WHAT" to stderr, so that a test can
///                                 kill the process at a chosen step;
///   PHOTOINJ_TEST_FAIL_WRITE=N    the N-th write step fails as if the disk were full (ENOSPC).
/// Returns true when this step is to fail (errno is then set to ENOSPC).
bool write_step(std::string_view what);
/// Starts the count of write steps again at 0 (for tests in one process).
void reset_write_steps();
}  // namespace test_hooks

}  // namespace photoinj
