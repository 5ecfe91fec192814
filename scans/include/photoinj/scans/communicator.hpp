#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// How the processes of one scan talk: a single process (serial), or MPI ranks when `photoinj scan` runs under
// mpirun/srun. Rank 0 owns the dataset and the journal; the other ranks send it their finished points. Only the
// thread that created the communicator calls it (MPI_THREAD_FUNNELED); the point-running threads never do.

#include <memory>
#include <string>

namespace photoinj::scans {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const { return 0; }
  virtual int size() const { return 1; }
  /// Processes of this scan on this node.
  virtual int local_size() const { return 1; }
  /// Cores this process may use: the CPUs of its affinity mask, shared out among the ranks on this node whose masks
  /// overlap it (no binding: the node's cores / ranks on the node; bound to a core: 1; to a socket: its cores /
  /// the ranks on it).
  virtual int cores() const;
  /// Rank 0's `text` replaces every other rank's.
  virtual void broadcast(std::string& text) { (void)text; }
  /// Sends one message to rank 0 (from a rank > 0).
  virtual void send_to_root(const std::string& message) { (void)message; }
  /// On rank 0: a message from another rank if one has arrived (non-blocking).
  virtual bool poll(std::string& message) {
    (void)message;
    return false;
  }
  virtual void barrier() {}
  /// Ends every rank of the scan (after an error on one of them, so that none waits forever).
  [[noreturn]] virtual void abort(int code);
  virtual bool is_mpi() const { return false; }
};

/// True when this process was started by an MPI launcher with more than one process (Open MPI's
/// OMPI_COMM_WORLD_SIZE, MPICH/Intel MPI's PMI_SIZE, or PMIx's PMIX_RANK with SLURM_NTASKS/PMI_SIZE); a plain run
/// never touches MPI. PHOTOINJ_MPI=0 forces serial, PHOTOINJ_MPI=1 forces MPI_Init.
bool launched_by_mpi();

/// MPI when launched_by_mpi() and photoinj was built with MPI (InputError otherwise), else serial. MPI is
/// initialized here and finalized when the communicator is destroyed.
std::unique_ptr<Communicator> make_communicator();

}  // namespace photoinj::scans
