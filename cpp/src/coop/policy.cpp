#include "uvms/coop/policy.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "uvms/icat/pinv_reg.hpp"

namespace uvms::coop {

double computeMu(const Vector6& xref, const Vector6& xstar, double mu0, double lengthM) noexcept {
  Vector6 d = xref - xstar;
  if (lengthM > 0.0) d.tail<3>() *= lengthM;
  return mu0 + d.norm();
}

Status admissibleSubspace(const Matrix6& Qs, const icat::Regularisation& reg, Matrix6& H) noexcept {
  if (!Qs.allFinite()) {
    H.setZero();
    return Status::NonFiniteInput;
  }
  // G^T G = V diag(e) V^T (e = sigma^2);  pinv_reg(G^T G) = V diag(e / (e^2 + b(e))) V^T.
  const Matrix6 GtG = Qs.transpose() * Qs;
  Eigen::SelfAdjointEigenSolver<Matrix6> es(GtG);
  if (es.info() != Eigen::Success) {
    H.setZero();
    return Status::InvalidArgument;
  }
  Vector6 f;
  for (int i = 0; i < 6; ++i) {
    const double e = std::max(0.0, es.eigenvalues()(i));
    f(i) = icat::regInverse(e, reg.lambda, reg.eta);
  }
  const Matrix6& V = es.eigenvectors();
  const Matrix6 pinvN = V * f.asDiagonal() * V.transpose();
  H.noalias() = Qs * pinvN * Qs.transpose();
  H = 0.5 * (H + H.transpose()).eval();
  return Status::Ok;
}

Status outputScale(ConstVectorRef qdot, ConstVectorRef v, ConstVectorRef qdotMax, ConstVectorRef vMax,
                   double& scale) noexcept {
  scale = 1.0;
  if (qdot.size() != qdotMax.size() || v.size() != vMax.size()) return Status::SizeMismatch;
  if (!qdot.allFinite() || !v.allFinite()) return Status::NonFiniteInput;
  double s = 1.0;
  auto apply = [&s](double x, double lim) {
    if (lim > 0.0 && std::isfinite(lim) && std::abs(x) > lim) s = std::min(s, lim / std::abs(x));
  };
  for (Eigen::Index i = 0; i < qdot.size(); ++i) apply(qdot(i), qdotMax(i));
  for (Eigen::Index i = 0; i < v.size(); ++i) apply(v(i), vMax(i));
  scale = s;
  return Status::Ok;
}

Coordinator::Coordinator(const PolicyParams& params, int maxAgents) : params_(params), maxAgents_(maxAgents) {
  if (maxAgents < 2 || maxAgents > kMaxAgents)
    throw std::invalid_argument("coop policy: number of agents " + std::to_string(maxAgents) +
                                " outside 2.." + std::to_string(kMaxAgents));
  if (!(params.mu0 > 0.0) || !std::isfinite(params.mu0))
    throw std::invalid_argument("coop policy: mu0 must be > 0");
  if (params.mu_length_m < 0.0) throw std::invalid_argument("coop policy: mu_length_m must be >= 0");
  if (params.projection.lambda < 0.0 || params.projection.eta < 0.0 || params.subspace.lambda < 0.0 ||
      params.subspace.eta < 0.0)
    throw std::invalid_argument("coop policy: projection/subspace lambda and eta must be >= 0");
  halves_ = HalvesMatrix::Zero(6, maxAgents);
}

Status Coordinator::combine(const Proposal* p, int n, int self, Vector6& xc) noexcept {
  xc.setZero();
  lastN_ = 0;
  if (p == nullptr || n < 1 || n > maxAgents_ || self < 0 || self >= n) return Status::InvalidArgument;
  for (int i = 0; i < n; ++i)
    if (!p[i].xdot.allFinite() || !std::isfinite(p[i].mu) || !p[i].H.allFinite())
      return Status::NonFiniteInput;

  // Weighted (or plain) mean, always in the given (ascending id) order.
  Vector6 num = Vector6::Zero();
  double den = 0.0;
  for (int i = 0; i < n; ++i) {
    const double w = params_.kind == PolicyKind::Mean ? 1.0 : p[i].mu;
    if (!(w > 0.0)) return Status::InvalidArgument;
    num += w * p[i].xdot;
    den += w;
  }
  xhat_ = num / den;
  halves_.setZero(6, n);
  if (params_.kind != PolicyKind::Projected) {
    for (int i = 0; i < n; ++i) halves_.col(i) = xhat_;
    xc = xhat_;
    lastN_ = n;
    return Status::Ok;
  }

  // Extended: chain constraint C (6(n-1) x 6n), null-space projector I - C# C, own half.
  const int n6 = 6 * n;
  C_.setZero(6 * (n - 1), n6);
  for (int k = 0; k + 1 < n; ++k) {
    C_.block<6, 6>(6 * k, 6 * k) = p[k].H;
    C_.block<6, 6>(6 * k, 6 * (k + 1)) = -p[k + 1].H;
  }
  CtC_.resize(n6, n6);
  CtC_.noalias() = C_.transpose() * C_;
  eig_.compute(CtC_);
  if (eig_.info() != Eigen::Success) return Status::InvalidArgument;
  // nullP = V diag(1 - sigma^2 / (sigma^2 + b(sigma))) V^T, sigma = sqrt(eigenvalue of C^T C).
  const WorkMatrix& V = eig_.eigenvectors();
  VD_.resize(n6, n6);
  for (int j = 0; j < n6; ++j) {
    const double e = std::max(0.0, eig_.eigenvalues()(j));
    const double sigma = std::sqrt(e);
    const double f = sigma * icat::regInverse(sigma, params_.projection.lambda, params_.projection.eta);
    VD_.col(j) = (1.0 - f) * V.col(j);
  }
  nullP_.resize(n6, n6);
  nullP_.noalias() = VD_ * V.transpose();
  for (int i = 0; i < n; ++i) {
    Vector6 zi = Vector6::Zero();
    for (int k = 0; k < n; ++k) zi.noalias() += nullP_.block<6, 6>(6 * i, 6 * k) * xhat_;
    halves_.col(i).noalias() = p[i].H * zi;
  }
  xc = halves_.col(self);
  lastN_ = n;
  return Status::Ok;
}

}  // namespace uvms::coop
