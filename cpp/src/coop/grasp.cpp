#include "uvms/coop/grasp.hpp"

#include <cmath>
#include <stdexcept>

#include "uvms/model/lie.hpp"

namespace uvms::coop {

Isometry graspRotation(double yaw) noexcept {
  Matrix3 R;  // the grasp frame in the object frame: a rotation about z
  R << std::cos(yaw), -std::sin(yaw), 0, std::sin(yaw), std::cos(yaw), 0, 0, 0, 1;
  Isometry tTo = Isometry::Identity();
  tTo.linear() = R.transpose();
  return tTo;
}

UvmsState graspStartState(const UvmsModel& m, const Isometry& wTo, const Isometry& toolToObject) {
  if (m.numArms() < 1) throw std::invalid_argument("grasp start: the model has no arm");
  UvmsState s(m);
  s.q = m.q0();
  s.wTv = Isometry::Identity();
  UvmsData d(m);
  if (!ok(updateKinematics(m, s, d)))
    throw std::invalid_argument("grasp start: cannot evaluate the kinematics at the nominal posture");
  const Isometry vTt = d.arm[0].wTt;  // with wTv = I
  s.wTv = wTo * toolToObject.inverse() * vTt.inverse();
  s.wTv.linear() = orthonormalize(s.wTv.linear());
  return s;
}

}  // namespace uvms::coop
