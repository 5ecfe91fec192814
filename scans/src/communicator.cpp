// SPDX-License-Identifier: GPL-3.0-or-later
// Serial and MPI communicators for scans (see communicator.hpp).
#include "photoinj/scans/communicator.hpp"

#include <sched.h>

#include <thread>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "photoinj/common/error.hpp"

#if defined(PHOTOINJ_WITH_MPI)
// The C API only: keep Open MPI's and MPICH's deprecated C++ bindings out (they need libmpi_cxx).
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace photoinj::scans {

void Communicator::abort(int code) { std::exit(code); }

int Communicator::cores() const {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0 && CPU_COUNT(&set) > 0) return CPU_COUNT(&set);
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

namespace {
int env_int(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? std::atoi(v) : 0;
}
}  // namespace

bool launched_by_mpi() {
  if (const char* force = std::getenv("PHOTOINJ_MPI"); force && *force) return std::strcmp(force, "0") != 0;
  if (env_int("OMPI_COMM_WORLD_SIZE") > 1) return true;
  if (env_int("PMI_SIZE") > 1) return true;
  if (std::getenv("PMIX_RANK") && env_int("SLURM_NTASKS") > 1) return true;
  return false;
}

#if defined(PHOTOINJ_WITH_MPI)
namespace {

constexpr int kTagResult = 17;

class MpiCommunicator final : public Communicator {
 public:
  MpiCommunicator() {
    int initialized = 0;
    MPI_Initialized(&initialized);
    if (!initialized) {
      int provided = 0;
      MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided);
      owns_ = true;
    }
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
    MPI_Comm node;
    MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank_, MPI_INFO_NULL, &node);
    MPI_Comm_size(node, &local_size_);
    // Share this rank's CPUs with the ranks on the node whose affinity masks overlap it.
    cpu_set_t mine;
    CPU_ZERO(&mine);
    sched_getaffinity(0, sizeof mine, &mine);
    std::vector<cpu_set_t> all(static_cast<std::size_t>(local_size_));
    MPI_Allgather(&mine, sizeof mine, MPI_BYTE, all.data(), sizeof mine, MPI_BYTE, node);
    int sharers = 0;
    for (cpu_set_t& other : all) {
      cpu_set_t both;
      CPU_AND(&both, &mine, &other);
      sharers += CPU_COUNT(&both) > 0;
    }
    cores_ = std::max(1, CPU_COUNT(&mine) / std::max(1, sharers));
    MPI_Comm_free(&node);
  }
  ~MpiCommunicator() override {
    if (owns_) {
      int finalized = 0;
      MPI_Finalized(&finalized);
      if (!finalized) MPI_Finalize();
    }
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  int local_size() const override { return local_size_; }
  int cores() const override { return cores_; }
  bool is_mpi() const override { return true; }

  void broadcast(std::string& text) override {
    unsigned long long n = text.size();
    MPI_Bcast(&n, 1, MPI_UNSIGNED_LONG_LONG, 0, MPI_COMM_WORLD);
    text.resize(n);
    if (n > 0) MPI_Bcast(text.data(), static_cast<int>(n), MPI_CHAR, 0, MPI_COMM_WORLD);
  }
  void send_to_root(const std::string& message) override {
    MPI_Send(message.data(), static_cast<int>(message.size()), MPI_CHAR, 0, kTagResult, MPI_COMM_WORLD);
  }
  bool poll(std::string& message) override {
    int flag = 0;
    MPI_Status status;
    MPI_Iprobe(MPI_ANY_SOURCE, kTagResult, MPI_COMM_WORLD, &flag, &status);
    if (!flag) return false;
    int count = 0;
    MPI_Get_count(&status, MPI_CHAR, &count);
    message.resize(static_cast<std::size_t>(count));
    MPI_Recv(message.data(), count, MPI_CHAR, status.MPI_SOURCE, kTagResult, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    return true;
  }
  void barrier() override { MPI_Barrier(MPI_COMM_WORLD); }
  [[noreturn]] void abort(int code) override {
    MPI_Abort(MPI_COMM_WORLD, code);
    std::exit(code);
  }

 private:
  bool owns_ = false;
  int rank_ = 0, size_ = 1, local_size_ = 1, cores_ = 1;
};

}  // namespace
#endif

std::unique_ptr<Communicator> make_communicator() {
  if (!launched_by_mpi()) return std::make_unique<Communicator>();
#if defined(PHOTOINJ_WITH_MPI)
  return std::make_unique<MpiCommunicator>();
#else
  throw InputError(
      "photoinj scan: started by an MPI launcher, but this photoinj was built without MPI "
      "(configure with -DPHOTOINJ_ENABLE_MPI=ON, or set PHOTOINJ_MPI=0 to run each process alone)");
#endif
}

}  // namespace photoinj::scans
