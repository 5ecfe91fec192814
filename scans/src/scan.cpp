// SPDX-License-Identifier: GPL-3.0-or-later
// The scan engine (see scan.hpp). Durability scheme, in order of events:
//   1. start: the dataset (all points status 0, or the resumed state) is written atomically to OUT, which also
//      proves OUT is writable; the journal OUT.journal is created with a header binding it to the config.
//   2. each finished point: its record is appended to the journal with one write(2) + fdatasync, then applied to
//      the dataset in memory; every snapshot_every_s the dataset is written atomically (tmp + fsync + rename).
//   3. end: the final dataset is written atomically, then the journal is deleted.
// A SIGKILL at any moment leaves OUT a complete HDF5 snapshot (the old or the new one) and the journal holding
// every finished point (a torn last line is dropped by its checksum); --resume folds the journal into OUT.
#include "photoinj/scans/scan.hpp"

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "photoinj/common/error.hpp"
#include "photoinj/common/output.hpp"
#include "photoinj/fieldmaps/beamline.hpp"
#include "photoinj/physics/laser.hpp"
#include "photoinj/scans/dataset.hpp"
#include "photoinj/scans/journal.hpp"

namespace photoinj::scans {

namespace fs = std::filesystem;

Shard Shard::parse(std::string_view text) {
  const std::string t(text);
  const auto bad = [&](const std::string& why) {
    return InputError("--shard '" + t + "': " + why + " (expected I/N with 0 <= I < N, e.g. 0/4)");
  };
  const std::size_t slash = t.find('/');
  if (slash == std::string::npos) throw bad("no '/'");
  Shard s;
  auto parse_int = [&](const std::string& part, int& v) {
    auto [p, ec] = std::from_chars(part.data(), part.data() + part.size(), v);
    if (ec != std::errc() || p != part.data() + part.size() || part.empty())
      throw bad("'" + part + "' is not an integer");
  };
  parse_int(t.substr(0, slash), s.index);
  parse_int(t.substr(slash + 1), s.count);
  if (s.count < 1) throw bad("N must be at least 1");
  if (s.index < 0 || s.index >= s.count) throw bad("I must be in [0, N)");
  return s;
}

std::string first_difference(const std::string& stored, const std::string& given) {
  std::istringstream a(stored), b(given);
  std::string la, lb;
  for (int line = 1;; ++line) {
    const bool ga = static_cast<bool>(std::getline(a, la));
    const bool gb = static_cast<bool>(std::getline(b, lb));
    if (!ga && !gb) return "";
    if (!ga) la = "<end>";
    if (!gb) lb = "<end>";
    if (la != lb) return "line " + std::to_string(line) + ": '" + la + "' in the file, '" + lb + "' in the scan";
  }
}

namespace {

using Clock = std::chrono::steady_clock;

// Finished points handed from the worker threads to the thread that owns the journal (or MPI).
class ResultQueue {
 public:
  void push(PointRecord r) {
    {
      std::lock_guard<std::mutex> lock(m_);
      q_.push_back(std::move(r));
    }
    cv_.notify_one();
  }
  // Waits up to `timeout` for at least one record; returns everything queued.
  std::deque<PointRecord> take(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(m_);
    cv_.wait_for(lock, timeout, [&] { return !q_.empty(); });
    std::deque<PointRecord> out;
    out.swap(q_);
    return out;
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<PointRecord> q_;
};

// A pool of worker threads running this process's points; joined on destruction (also when unwinding).
class Workers {
 public:
  Workers(const ScanConfig& config, const std::vector<std::size_t>& points, const PointRunner& runner, int jobs,
          int threads_per_point, ResultQueue& queue) {
    for (int w = 0; w < jobs; ++w) {
      threads_.emplace_back([&, threads_per_point] {
        // Each worker has its own OpenMP team (ICVs are per thread): the tracker's particle loops use
        // threads_per_point threads inside this point, independently of the other workers.
        omp_set_num_threads(threads_per_point);
        for (;;) {
          if (stop_.load()) return;
          const std::size_t j = next_.fetch_add(1);
          if (j >= points.size()) return;
          const std::size_t index = points[j];
          PointRecord rec;
          try {
            const physics::TrackSettings settings = track_settings(config, index);
            rec = record_of(config, index, runner(settings));
          } catch (const std::exception& e) {
            rec = failed_record(config, index, e.what());
          } catch (...) {
            rec = failed_record(config, index, "unknown exception");
          }
          queue.push(std::move(rec));
        }
      });
    }
  }
  ~Workers() {
    stop_.store(true);
    for (auto& t : threads_) t.join();
  }

 private:
  std::vector<std::thread> threads_;
  std::atomic<std::size_t> next_{0};
  std::atomic<bool> stop_{false};
};

// What rank 0 prepares: the dataset in memory (fresh or resumed, journal folded in) and the points still to run.
struct Prepared {
  std::optional<JournalLock> lock;  ///< held until the scan ends
  Dataset ds;
  std::vector<std::size_t> remaining;
  std::size_t already = 0;
  bool on_disk = false;  ///< the file at OUT already holds exactly `ds` (a --resume with nothing to fold in)
};

Prepared prepare_locked(const ScanConfig& config, const ScanOptions& o, const ImageRenderer& renderer);

Prepared prepare(const ScanConfig& config, const ScanOptions& o, const ImageRenderer& renderer) {
  try {
    return prepare_locked(config, o, renderer);
  } catch (...) {
    // Leave no empty journal behind a refused or failed start (merge would take it for an unfinished scan).
    std::error_code ec;
    const std::string j = Journal::path_for(o.out);
    if (fs::exists(j, ec) && fs::file_size(j, ec) == 0) fs::remove(j, ec);
    throw;
  }
}

Prepared prepare_locked(const ScanConfig& config, const ScanOptions& o, const ImageRenderer& renderer) {
  const std::string config_text = config.resolved_toml();
  const std::string shard_text = o.shard.whole() ? "" : o.shard.text();
  const std::string journal_path = Journal::path_for(o.out);
  const std::string scan_name = config.source_file.empty() ? std::string("the scan") : config.source_file;
  Prepared p;
  std::error_code ec;
  const bool have_file = fs::exists(o.out, ec);
  // Lock first (so a second scan on the same file stops here, before touching anything). The journal of a previous
  // scan is emptied (unless resuming) only once the new dataset is written: a fresh scan that cannot write leaves
  // both the previous dataset and its journal as they were.
  try {
    p.lock.emplace(journal_path, false);
  } catch (const InputError& e) {
    if (!fs::is_directory(fs::absolute(o.out).parent_path(), ec))
      throw InputError(o.out + ": cannot write the dataset (its directory does not exist)");
    throw;
  }
  if (o.resume && have_file) {
    try {
      p.ds = read_dataset(o.out);
    } catch (const InputError& e) {
      throw InputError(o.out + ": cannot resume: " + e.what());
    }
    if (p.ds.config != config_text)
      throw InputError(o.out + ": was made from another scan config than " + scan_name + " (" +
                       first_difference(p.ds.config, config_text) + "); --resume refuses to mix them");
    if (p.ds.shard != shard_text)
      throw InputError(o.out + ": is " + (p.ds.shard.empty() ? "a whole scan" : "shard " + p.ds.shard) + ", not " +
                       (shard_text.empty() ? "the whole scan" : "shard " + shard_text) + "; --resume refuses");
  } else {
    std::vector<std::vector<float>> images;
    for (std::size_t l = 0; l < config.lasers.size(); ++l) {
      try {
        images.push_back(renderer(config.lasers[l], config.image.size_px, config.image.fov_m));
      } catch (const InputError& e) {
        throw InputError(config.where("lasers") + ": lasers[" + std::to_string(l) + "]: " + e.what());
      }
    }
    p.ds = make_dataset(config, images, shard_text);
  }
  photoinj::remove_stale_temporaries(o.out);  // only photoinj's own temporaries of dead processes
  std::size_t folded = 0;
  if (o.resume) {
    for (const PointRecord& r : Journal::recover(journal_path, config_text, shard_text))
      if (r.index < p.ds.n_points() && o.shard.contains(r.index)) {
        apply(p.ds, r);
        ++folded;
      }
  }
  // A fresh dataset is written at once (it proves OUT writable before any point runs). A resumed file is left
  // byte for byte as it is unless the journal adds points to it: HDF5 stamps every object with the time it was
  // written, so a needless rewrite of a finished dataset would change its SHA-256, which models record
  // (`train --resume`, `evaluate`) and data/SHA256SUMS checks.
  p.on_disk = o.resume && have_file && folded == 0;
  if (!p.on_disk) write_dataset(o.out, p.ds);
  if (!o.resume) p.lock->truncate();
  std::vector<bool> wanted(p.ds.n_points(), o.only.empty());
  for (std::size_t i : o.only)
    if (i < wanted.size()) wanted[i] = true;
  for (std::size_t i = 0; i < p.ds.n_points(); ++i) {
    if (!o.shard.contains(i)) continue;
    if (p.ds.status[i] != kNotRun)
      ++p.already;
    else if (wanted[i])
      p.remaining.push_back(i);
  }
  return p;
}

std::string join_indices(const std::vector<std::size_t>& v) {
  std::string s;
  for (std::size_t i : v) s += std::to_string(i) + " ";
  return s;
}
std::vector<std::size_t> split_indices(const std::string& s) {
  std::vector<std::size_t> v;
  std::istringstream in(s);
  std::size_t i;
  while (in >> i) v.push_back(i);
  return v;
}

void run_points(const ScanConfig& config, const ScanOptions& o, Communicator& comm, const PointRunner& runner,
                const std::vector<std::size_t>& remaining, Prepared& prep, ScanSummary& sum);

// The limits of docs/formats.md, "Outputs and limits", checked before anything is allocated: the points of the
// whole scan (the product of its axes and lasers), the particles per point, and the dataset's memory.
void check_limits(const ScanConfig& config, const ScanOptions& o) {
  const std::string name = config.source_file.empty() ? std::string("the scan") : config.source_file;
  const double points = config.is_sampled() ? static_cast<double>(config.n_points())
                                            : static_cast<double>(config.lasers.size()) *
                                                  static_cast<double>(config.phase_deg.values.size()) *
                                                  static_cast<double>(config.solenoid.values.size());
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", points);
  const std::string shape = config.is_sampled() ? "sampled"
                                                : std::to_string(config.lasers.size()) + " lasers x " +
                                                      std::to_string(config.phase_deg.values.size()) + " phases x " +
                                                      std::to_string(config.solenoid.values.size()) + " solenoids";
  if (points > static_cast<double>(o.max_points))
    throw InputError(name + ": " + buf + " points (" + shape + ") exceed the limit of " + std::to_string(o.max_points) +
                     " points per scan (--max-points raises it)");
  if (config.particles < 1 || static_cast<std::uint64_t>(config.particles) > o.max_particles)
    throw InputError(config.where("particles") + ": " + std::to_string(config.particles) +
                     " macroparticles per point exceed the limit of " + std::to_string(o.max_particles) +
                     " (--max-particles raises it)");
  // The dataset in memory: per point its settings, status, message, seed, times and 13 values per screen; the
  // images (and the renderer's double-precision copy of one).
  const double per_point = 96.0 + 104.0 * static_cast<double>(config.screens.size());
  const double px = static_cast<double>(config.image.size_px) * static_cast<double>(config.image.size_px);
  const double bytes = points * per_point + static_cast<double>(config.lasers.size()) * px * 4.0 + px * 8.0;
  const double memory = static_cast<double>(physical_memory_bytes());
  if (memory > 0 && bytes > 0.5 * memory)
    throw InputError(name + ": the dataset of " + buf + " points needs about " + format_bytes(bytes) +
                     " of memory, more than half of this machine's " + format_bytes(memory) +
                     " (make the grid coarser or split it into several scans)");
}

}  // namespace

std::vector<NamedPath> scan_inputs(const ScanConfig& config) {
  std::vector<NamedPath> in;
  if (!config.source_file.empty()) in.push_back({"scan file", config.source_file});
  if (config.beamline != "fast" && config.beamline != "drift") {
    in.push_back({config.where("beamline"), config.beamline});
    try {
      for (const std::string& f : fieldmaps::load_beamline(config.beamline).field_files)
        in.push_back({"a field file of " + config.where("beamline"), f});
    } catch (const InputError&) {
      // A beamline that does not load is reported, with its key, by the runner.
    }
  }
  for (std::size_t l = 0; l < config.lasers.size(); ++l) {
    try {
      const physics::LaserSpec spec = physics::LaserSpec::parse(config.lasers[l]);
      if (spec.kind == physics::LaserSpec::Kind::Image)
        in.push_back({config.where("lasers") + ": lasers[" + std::to_string(l) + "]", spec.image_path});
    } catch (const InputError&) {
      // A bad spec is reported, with its key, when the images are rendered.
    }
  }
  return in;
}

ScanSummary run_scan(const ScanConfig& config, const ScanOptions& options, Communicator& comm) {
  const auto t0 = Clock::now();
  ScanOptions o = options;
  if (o.out.empty()) throw InputError("scan: no output file given (--out)");
  if (o.threads_per_point < 1) throw InputError("scan: --threads-per-point must be at least 1");
  // Before any work: the limits, and an output (or its journal) that would replace an input or a device.
  check_limits(config, o);
  const std::vector<NamedPath> inputs = scan_inputs(config);
  refuse_overwriting_inputs({"--out", o.out}, inputs);
  refuse_overwriting_inputs({"the journal of --out", Journal::path_for(o.out)}, inputs);
  const ImageRenderer renderer = o.renderer ? o.renderer : ImageRenderer(render_laser);
  // Every rank checks its own runner (loads the beamline) before any point starts.
  const PointRunner runner = o.runner ? o.runner : tracker_runner(config);

  ScanSummary sum;
  sum.points = config.n_points();
  sum.ranks = comm.size();
  for (std::size_t i = 0; i < sum.points; ++i) sum.in_shard += o.shard.contains(i);

  // Rank 0 prepares; the others learn the outcome (an error, or the points left) by broadcast.
  Prepared prep;
  std::string message;
  if (comm.rank() == 0) {
    try {
      prep = prepare(config, o, renderer);
      message = "OK " + std::to_string(prep.already) + " " + join_indices(prep.remaining);
    } catch (const InputError& e) {
      message = std::string("I") + e.what();
      if (!comm.is_mpi()) throw;
    } catch (const std::exception& e) {
      message = std::string("X") + e.what();
      if (!comm.is_mpi()) throw;
    }
  }
  comm.broadcast(message);
  if (message[0] == 'I') throw InputError(message.substr(1));
  if (message[0] == 'X') throw Error(message.substr(1));
  std::vector<std::size_t> remaining = split_indices(message.substr(3));
  sum.already = remaining.at(0);
  remaining.erase(remaining.begin());

  try {
    run_points(config, o, comm, runner, remaining, prep, sum);
  } catch (const std::exception& e) {
    // Past the broadcast the ranks no longer fail together: end them all, or the others would wait for ever (and
    // MPI_Finalize, run while unwinding, would wait for them).
    if (comm.size() > 1) {
      std::fprintf(stderr, "photoinj: error (MPI rank %d): %s\n", comm.rank(), e.what());
      std::fflush(stderr);
      comm.abort(1);
    }
    throw;
  }
  comm.barrier();
  sum.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return sum;
}

namespace {

void run_points(const ScanConfig& config, const ScanOptions& o, Communicator& comm, const PointRunner& runner,
                const std::vector<std::size_t>& remaining, Prepared& prep, ScanSummary& sum) {
  // This rank's points: every size-th of the remaining ones.
  std::vector<std::size_t> mine;
  for (std::size_t j = static_cast<std::size_t>(comm.rank()); j < remaining.size();
       j += static_cast<std::size_t>(comm.size()))
    mine.push_back(remaining[j]);

  int jobs = o.jobs;
  if (jobs <= 0) jobs = std::max(1, (o.cores > 0 ? o.cores : comm.cores()) / o.threads_per_point);
  jobs = static_cast<int>(std::max<std::size_t>(1, std::min<std::size_t>(static_cast<std::size_t>(jobs), mine.size())));
  sum.jobs = jobs;
  sum.threads_per_point = o.threads_per_point;

  ResultQueue queue;
  if (comm.rank() == 0) {
    Journal journal(Journal::path_for(o.out), prep.ds.config, prep.ds.shard);
    Progress progress(sum.already + remaining.size(), sum.already, o.progress);
    std::size_t processed = 0, failed_now = 0;
    const std::size_t failed_before = prep.ds.count(kFailed);
    auto last_snapshot = Clock::now();
    auto take = [&](const PointRecord& r) {
      journal.append(r);  // durable from here on
      apply(prep.ds, r);
      ++processed;
      failed_now += (r.status == kFailed);
      progress.update(sum.already + processed, failed_before + failed_now);
      if (o.on_progress)
        o.on_progress(sum.already + processed, failed_before + failed_now, sum.already + remaining.size());
    };
    {
      Workers workers(config, mine, runner, jobs, o.threads_per_point, queue);
      while (processed < remaining.size()) {
        for (const PointRecord& r : queue.take(std::chrono::milliseconds(comm.is_mpi() ? 5 : 200))) take(r);
        std::string line;
        while (comm.poll(line)) {
          PointRecord r;
          if (!parse_record(line, r) || r.index >= prep.ds.n_points())
            throw Error("scan: a corrupt result message arrived from another MPI rank");
          take(r);
        }
        if (std::chrono::duration<double>(Clock::now() - last_snapshot).count() >= o.snapshot_every_s) {
          write_dataset(o.out, prep.ds);
          last_snapshot = Clock::now();
        }
      }
    }
    if (processed > 0 || !prep.on_disk) write_dataset(o.out, prep.ds);
    journal.remove();
    progress.finish(sum.already + processed, failed_before + failed_now);
    sum.ran = processed;
    sum.done = 0;
    sum.failed = 0;
    for (std::size_t i = 0; i < prep.ds.n_points(); ++i) {
      if (!o.shard.contains(i)) continue;
      sum.done += prep.ds.status[i] == kDone;
      sum.failed += prep.ds.status[i] == kFailed;
      if (prep.ds.status[i] == kFailed && sum.first_error.empty()) sum.first_error = prep.ds.error[i];
    }
  } else {
    std::size_t sent = 0;
    Workers workers(config, mine, runner, jobs, o.threads_per_point, queue);
    while (sent < mine.size()) {
      for (const PointRecord& r : queue.take(std::chrono::milliseconds(200))) {
        comm.send_to_root(format_record(r));
        ++sent;
      }
    }
    sum.ran = sent;
  }
}

}  // namespace

}  // namespace photoinj::scans
