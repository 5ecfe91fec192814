#pragma once
// SPDX-License-Identifier: GPL-3.0-or-later
// SUNDIALS 6.4, wrapped once: RAII owners for the context, serial vectors, ERKStep/CVODE memory and the fixed-point
// nonlinear solver; one checker that throws NumericalError naming the SUNDIALS function that failed; and a typed
// right-hand-side trampoline (the C callback casts user_data back to the C++ object and calls its eval()).
// Private to physics/ (the headers of SUNDIALS are a PRIVATE dependency of photoinj_physics).

#include <arkode/arkode_erkstep.h>
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <string>
#include <utility>

#include "photoinj/common/error.hpp"

namespace photoinj::physics::sundials {

/// Throws NumericalError("<function> failed: <flag>") when a SUNDIALS call returns a negative flag.
inline int check(int flag, const char* function) {
  if (flag < 0) throw NumericalError(std::string("SUNDIALS ") + function + " failed with flag " + std::to_string(flag));
  return flag;
}
/// Throws NumericalError when a SUNDIALS constructor returns NULL.
template <class T>
T* check_ptr(T* p, const char* function) {
  if (p == nullptr) throw NumericalError(std::string("SUNDIALS ") + function + " returned NULL");
  return p;
}

class Context {
 public:
  Context() { check(SUNContext_Create(nullptr, &ctx_), "SUNContext_Create"); }
  ~Context() { SUNContext_Free(&ctx_); }
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;
  operator SUNContext() const { return ctx_; }  // NOLINT: passed to the C API

 private:
  SUNContext ctx_ = nullptr;
};

/// A serial N_Vector: SUNDIALS' reductions (the WRMS norm of the step controller) run in one fixed order, so the
/// step sequence of a particle never depends on the thread count.
class Vector {
 public:
  /// `fused`: enable the fused operations (one call for a linear combination of many vectors instead of a chain of
  /// pairwise sums: on 6-component vectors the per-call overhead dominates). Vectors SUNDIALS clones inherit it.
  Vector(sunindextype n, SUNContext ctx, bool fused = true) : v_(check_ptr(N_VNew_Serial(n, ctx), "N_VNew_Serial")) {
    if (fused) check(N_VEnableFusedOps_Serial(v_, SUNTRUE), "N_VEnableFusedOps_Serial");
  }
  ~Vector() {
    if (v_) N_VDestroy(v_);
  }
  Vector(const Vector&) = delete;
  Vector& operator=(const Vector&) = delete;
  N_Vector get() const { return v_; }
  double* data() const { return N_VGetArrayPointer(v_); }
  double& operator[](std::size_t i) const { return data()[i]; }

 private:
  N_Vector v_ = nullptr;
};

/// ERKStep memory.
class ErkMemory {
 public:
  explicit ErkMemory(void* mem) : mem_(check_ptr(mem, "ERKStepCreate")) {}
  ~ErkMemory() { ERKStepFree(&mem_); }
  ErkMemory(const ErkMemory&) = delete;
  ErkMemory& operator=(const ErkMemory&) = delete;
  void* get() const { return mem_; }

 private:
  void* mem_ = nullptr;
};

/// CVODE memory.
class CvodeMemory {
 public:
  explicit CvodeMemory(void* mem) : mem_(check_ptr(mem, "CVodeCreate")) {}
  ~CvodeMemory() { CVodeFree(&mem_); }
  CvodeMemory(const CvodeMemory&) = delete;
  CvodeMemory& operator=(const CvodeMemory&) = delete;
  void* get() const { return mem_; }

 private:
  void* mem_ = nullptr;
};

class NonlinearSolver {
 public:
  explicit NonlinearSolver(SUNNonlinearSolver s) : s_(check_ptr(s, "SUNNonlinSol_FixedPoint")) {}
  ~NonlinearSolver() {
    if (s_) SUNNonlinSolFree(s_);
  }
  NonlinearSolver(const NonlinearSolver&) = delete;
  NonlinearSolver& operator=(const NonlinearSolver&) = delete;
  SUNNonlinearSolver get() const { return s_; }

 private:
  SUNNonlinearSolver s_ = nullptr;
};

/// The C right-hand side for any `Rhs` with `int eval(double t, const double* y, double* ydot)` (0 success, > 0
/// recoverable, < 0 fatal). Exceptions never cross into C: they become a fatal return code.
template <class Rhs>
int rhs_trampoline(sunrealtype t, N_Vector y, N_Vector ydot, void* user_data) {
  auto* rhs = static_cast<Rhs*>(user_data);
  try {
    return rhs->eval(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
  } catch (...) {
    rhs->fail(std::current_exception());
    return -1;
  }
}

}  // namespace photoinj::physics::sundials
