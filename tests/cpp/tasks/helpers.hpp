// Shared helpers of the task tests: shipped models, random states, finite differences.
#pragma once
#include <random>
#include <string>

#include "uvms/model/lie.hpp"
#include "uvms/model/uvms_model.hpp"
#include "uvms/tasks/task.hpp"

namespace uvms::testing {

inline std::string configPath(const std::string& f) {
  return std::string(UVMS_SOURCE_DIR) + "/config/" + f;
}

// Random state: joints uniformly inside the URDF limits (away from them by `inset`), vehicle at a random
// position with a random orientation of tilt up to max_tilt and any heading.
inline UvmsState randomState(const UvmsModel& m, std::mt19937& rng, double max_tilt = 0.6,
                             double inset = 0.1) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  UvmsState s(m);
  const Vector lo = m.qMin(), hi = m.qMax();
  for (int i = 0; i < m.nq(); ++i) s.q(i) = lo(i) + inset + (hi(i) - lo(i) - 2 * inset) * u(rng);
  const Vector3 p(10 * u(rng) - 5, 10 * u(rng) - 5, 10 * u(rng));
  const Vector3 rpy(max_tilt * (2 * u(rng) - 1), max_tilt * (2 * u(rng) - 1), M_PI * (2 * u(rng) - 1));
  s.wTv = makeTransform(p, rpy);
  return s;
}

// The state moved along column k of ydot by h: q_k += h, p += h wRv e_j, or wRv <- wRv exp(h e_j).
inline UvmsState perturbed(const UvmsModel& m, const UvmsState& s, int k, double h) {
  UvmsState r = s;
  const int vc = m.vehicleColumn();
  if (k < vc) {
    r.q(k) += h;
  } else if (k < vc + 3) {
    r.wTv.translation() += h * s.wTv.linear().col(k - vc);
  } else {
    r.wTv.linear() = s.wTv.linear() * expSO3(h * Vector3::Unit(k - vc - 3));
  }
  return r;
}

// Relative error ||A - B||_F / max(||B||_F, floor).
inline double relErr(const Matrix& A, const Matrix& B, double floor = 1e-3) {
  return (A - B).norm() / std::max(B.norm(), floor);
}

}  // namespace uvms::testing
