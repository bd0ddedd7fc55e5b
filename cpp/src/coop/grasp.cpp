#include "uvms/coop/grasp.hpp"

#include <cmath>

#include "uvms/model/lie.hpp"

namespace uvms::coop {

Isometry toolToObjectForGraspYaw(double yaw_deg) noexcept {
  constexpr double kPi = 3.14159265358979323846;
  const double a = yaw_deg * kPi / 180.0;
  Isometry T = Isometry::Identity();
  T.linear() << std::cos(a), std::sin(a), 0.0, -std::sin(a), std::cos(a), 0.0, 0.0, 0.0, 1.0;
  return T;
}

Status vehiclePoseHolding(const UvmsModel& model, ConstVectorRef q, const Isometry& wTo, double yaw_deg,
                          Isometry& wTv) {
  if (q.size() != model.nq()) return Status::SizeMismatch;
  if (!q.allFinite() || !wTo.matrix().allFinite() || !std::isfinite(yaw_deg)) return Status::NonFiniteInput;
  UvmsState s(model);
  s.q = q;
  s.wTv = Isometry::Identity();
  UvmsData d(model);
  const Status st = updateKinematics(model, s, d);
  if (!ok(st)) return st;
  if (d.arm.empty()) return Status::InvalidArgument;
  const Isometry vTt = d.arm[0].wTt;  // with wTv = I
  const Isometry wTt = wTo * toolToObjectForGraspYaw(yaw_deg).inverse();
  wTv = wTt * vTt.inverse();
  wTv.linear() = orthonormalize(wTv.linear());
  return Status::Ok;
}

}  // namespace uvms::coop
