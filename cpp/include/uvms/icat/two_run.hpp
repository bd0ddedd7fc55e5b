// Two-run scheme: tool-frame velocity conditioning and optimisation (algorithm.md section 7).
//
// System velocity ydot (dof = nq + 6) = M xdot + Nq qdot, with xdot the 6-D tool (object) twist and
// qdot the nq arm joint velocities. For the standard layout ydot = [qdot; nu; omega] and tool Jacobian
// J_t = [J S] (J 6 x nq, S 6 x 6 invertible): M = [0; S^-1], Nq = [I; -S^-1 J] (changeOfVariables()).
//
//   FIRST_RUN  over qdot with xdot as a parameter: qdot(xdot) = rho + P xdot (no saturation, ever).
//   SECOND_RUN over xdot with J~_k = J_k (M + Nq P), r~_k = xref_k - J_k Nq rho: xdot* and the
//              second-run projector Q~_s stored just before the named tool level (for H of 8.3).
//   COMPOSE    qdot = rho + P xdot, ydot = M xdot + Nq qdot (v = the last 6 entries of ydot).
//
// Level inputs (J_k w.r.t. ydot, activations, references, transition a_T) are read from the same
// HierarchyData used by the one-run solve(); per-level (lambda, eta), w and the damping level come
// from the HierarchyModel. Saturation in the HierarchyModel is ignored here (it would break
// linearity in xdot); apply coordinated output scaling outside (algorithm.md 8.5).
// All functions are allocation-free and noexcept once TwoRunData is constructed.
#pragma once
#include <memory>
#include <string>

#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"
#include "uvms/icat/hierarchy.hpp"

namespace uvms::icat {

// Throws std::invalid_argument if hierarchy.dof() <= 6 or toolLevel is non-empty and not a level name.
class TwoRunModel {
 public:
  TwoRunModel(const HierarchyModel& hierarchy, const std::string& toolLevel = "");
  int dof() const noexcept { return dof_; }
  int nq() const noexcept { return dof_ - 6; }
  static constexpr int nx = 6;
  int toolLevel() const noexcept { return toolLevel_; }  // -1: none (Qs stays I_6)

 private:
  int dof_ = 0;
  int toolLevel_ = -1;
};

class TwoRunData {
 public:
  TwoRunData(const TwoRunModel& model, const HierarchyModel& hierarchy);

  // Inputs (set every cycle; sizes fixed).
  Matrix M;   // dof x 6
  Matrix Nq;  // dof x nq

  // First-run outputs.
  Vector rho;  // nq
  Matrix P;    // nq x 6
  // Second-run outputs.
  Vector xdot;  // 6: optimal tool twist xdot*
  Matrix Qs;    // 6 x 6: second-run projector just before the tool level (I_6 if none)
  // Composition outputs.
  Vector qdot;  // nq
  Vector ydot;  // dof

  // Internal workspace (do not use).
  struct Workspace;
  struct WorkspaceDeleter {
    void operator()(Workspace* w) const noexcept;
  };
  std::unique_ptr<Workspace, WorkspaceDeleter> ws;
};

// M = [0; S^-1], Nq = [I; -S^-1 J] for ydot = [qdot; v] (J: 6 x nq arm tool Jacobian, S: 6 x 6).
// Returns InvalidArgument if S is singular (LU pivot test), NonFiniteInput on NaN/Inf (M, Nq zeroed).
Status changeOfVariables(ConstMatrixRef J, const Matrix6& S, MatrixRef M, MatrixRef Nq) noexcept;

// FIRST_RUN: fills data.rho, data.P from data.M, data.Nq and the level inputs of `levels`.
Status firstRun(const TwoRunModel& model, const HierarchyModel& hierarchy, const HierarchyData& levels,
                TwoRunData& data) noexcept;

// The first run with a numeric xdot (rhs xref_k - J_k M xdot), for checking affinity: qdot out (nq).
Status firstRunNumeric(const TwoRunModel& model, const HierarchyModel& hierarchy, const HierarchyData& levels,
                       TwoRunData& data, ConstVectorRef xdot, VectorRef qdot) noexcept;

// SECOND_RUN: needs firstRun() done; fills data.xdot and data.Qs.
Status secondRun(const TwoRunModel& model, const HierarchyModel& hierarchy, const HierarchyData& levels,
                 TwoRunData& data) noexcept;

// COMPOSE with a given tool twist (xdot* or a cooperative xdot_c): data.qdot, data.ydot.
Status compose(const TwoRunModel& model, TwoRunData& data, ConstVectorRef xdot) noexcept;

// firstRun + secondRun + compose(data.xdot).
Status twoRun(const TwoRunModel& model, const HierarchyModel& hierarchy, const HierarchyData& levels,
              TwoRunData& data) noexcept;

}  // namespace uvms::icat
