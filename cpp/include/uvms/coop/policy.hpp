// Coordination policies of algorithm.md 8.2-8.5 for N >= 2 agents carrying one object.
//
//   mean      xdot_c = (1/N) sum_i xdot_i*                                  (paper, 6 numbers)
//   weighted  xdot_c = sum_i mu_i xdot_i* / sum_i mu_i,                     (7 numbers)
//             mu_i = mu0 + |W (xdot_ref - xdot_i*)|, computed by agent i and sent as a number
//   projected xhat = weighted mean; C = the (N-1) x N block chain [H_1 -H_2 0 ..; 0 H_2 -H_3 ..; ..]
//             (for N = 2 exactly C = [H_a -H_b]), H = blkdiag(H_i):
//             [xt_1; ..; xt_N] = H (I - C# C) [xhat; ..; xhat], agent i applies its own half xt_i.
//             null(C) = {z : H_1 z_1 = .. = H_N z_N}, the same for any connected set of pairwise rows,
//             so for exact orthogonal projectors every half equals the orthogonal projection of xhat
//             on the intersection of all range(H_i). C# C is built with the iCAT regularisation
//             (sigma -> sigma^2 / (sigma^2 + b(sigma)), b = DecBell(sigma; 0, eta; 0, lambda)).
//
// Every agent evaluates the same formula on the same exchanged numbers in the same (ascending
// agent id) order, so all agents obtain bit-identical results. Allocation-free after construction.
#pragma once
#include <Eigen/Eigenvalues>

#include "uvms/coop/messages.hpp"
#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"
#include "uvms/icat/hierarchy.hpp"

namespace uvms::coop {

struct PolicyParams {
  PolicyKind kind = PolicyKind::Weighted;
  double mu0 = 1e-3;                // mu_i = mu0 + |xdot_ref - xdot_i*|
  double mu_length_m = 0.0;         // 0: plain 2-norm; L > 0: norm with weights diag(1,1,1,L,L,L)
  icat::Regularisation projection;  // regularisation of C# C (extended policy)
  icat::Regularisation subspace;    // regularisation of H = G pinv_reg(G^T G) G^T
};

// mu_i of algorithm.md 8.3 step 3.
double computeMu(const Vector6& xref, const Vector6& xstar, double mu0, double lengthM = 0.0) noexcept;

// Admissible tool-velocity subspace (H-a) from the second-run projector Q~_s just before the tool
// level: H = G pinv_reg(G^T G; lambda, eta) G^T with G = Q~_s. Symmetric, eigenvalues in [0, 1].
// NaN/Inf -> NonFiniteInput and H = 0.
Status admissibleSubspace(const Matrix6& Qs, const icat::Regularisation& reg, Matrix6& H) noexcept;

// Output scale factor s_i in (0, 1] (algorithm.md 8.5): the largest s <= 1 with |s qdot_j| <=
// qdot_max_j and |s v_k| <= v_max_k (limits <= 0 or infinite: unlimited). NaN -> 0 is never returned:
// a non-finite input gives NonFiniteInput and scale = 1 is left for the caller to discard.
Status outputScale(ConstVectorRef qdot, ConstVectorRef v, ConstVectorRef qdotMax, ConstVectorRef vMax,
                   double& scale) noexcept;

// Workspace matrices bounded by kMaxAgents: inline storage, so resizing and every Eigen temporary
// (including the eigen-solver's) stay off the heap.
using WorkMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6 * kMaxAgents, 6 * kMaxAgents>;
using WorkVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6 * kMaxAgents, 1>;
using HalvesMatrix = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kMaxAgents>;

class Coordinator {
 public:
  // Throws std::invalid_argument for maxAgents outside 2..kMaxAgents or negative parameters.
  Coordinator(const PolicyParams& params, int maxAgents = kMaxAgents);
  const PolicyParams& params() const noexcept { return params_; }

  // Common velocity from n proposals in ascending agent-id order; xc = the half of agent `self`
  // (for mean/weighted every half is the common value). n == 1 (no partner heard yet) returns the
  // agent's own proposal (projected on its own range(H) for the extended policy).
  // n outside 1..maxAgents, self outside 0..n-1 -> InvalidArgument; NaN -> NonFiniteInput; xc = 0 then.
  Status combine(const Proposal* p, int n, int self, Vector6& xc) noexcept;

  // Diagnostics of the last combine(): the weighted mean xhat and every agent's half (6 x n).
  const Vector6& weightedMean() const noexcept { return xhat_; }
  const HalvesMatrix& halves() const noexcept { return halves_; }
  int lastCount() const noexcept { return lastN_; }

 private:
  PolicyParams params_;
  int maxAgents_;
  Vector6 xhat_ = Vector6::Zero();
  HalvesMatrix halves_;  // 6 x n of the last combine
  WorkMatrix C_, CtC_, nullP_, VD_;
  Eigen::SelfAdjointEigenSolver<WorkMatrix> eig_;
  int lastN_ = 0;
};

}  // namespace uvms::coop
