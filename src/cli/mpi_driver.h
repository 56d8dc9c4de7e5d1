// SPDX-License-Identifier: MIT
// Private: `tritrace render` and `tritrace trace` across processes with MPI (built when CMake
// finds MPI; see docs/distributed.md).
#pragma once

#include "commands.h"

namespace tritrace::cli::mpi {

/// True when this process was started by mpirun/mpiexec/srun (their environment variables).
bool launched_by_mpi();

/// MPI_Init_thread on construction and MPI_Finalize on destruction.
class Session {
public:
    Session(int* argc, char*** argv);
    ~Session();
    Session(const Session&) = delete;
    Session& operator=(const Session&) = delete;
    int rank() const noexcept { return rank_; }
    int size() const noexcept { return size_; }

private:
    int rank_ = 0, size_ = 1;
};

/// Image-parallel rendering: every rank builds the scene; rank 0 hands out tiles dynamically
/// (and renders too), gathers them and writes the image, identical to a single process's.
int run_render(const Session& s, const RenderArgs& args, double timeout_s);
/// Ray chunks handed out dynamically; rank 0 gathers the hits and writes them in ray order.
int run_trace(const Session& s, const TraceArgs& args, double timeout_s);

} // namespace tritrace::cli::mpi
