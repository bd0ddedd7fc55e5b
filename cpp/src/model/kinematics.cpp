// Per-cycle kinematics of algorithm.md section 4 (and 6 for two arms). No heap allocation: only
// fixed-size Eigen temporaries and writes into storage preallocated by UvmsData's constructor.
#include <cmath>

#include "uvms/model/lie.hpp"
#include "uvms/model/uvms_model.hpp"

namespace uvms {

namespace {

void zeroOutputs(UvmsData& d) noexcept {
  d.wRv.setIdentity();
  d.Jv.setZero();
  for (auto& a : d.arm) {
    a.bTe = a.wTb = a.wTe = a.wTt = Isometry::Identity();
    a.bJe.setZero();
    a.J.setZero();
    a.S.setZero();
    a.Jt.setZero();
    a.joint_origin.setZero();
    a.joint_axis.setZero();
  }
  for (auto& c : d.camera) {
    c.wTc = Isometry::Identity();
    c.J.setZero();
  }
}

bool sizesMatch(const UvmsModel& m, const UvmsData& d) noexcept {
  if (d.state.q.size() != m.nq() || d.Jv.cols() != m.dof() || d.arm.size() != m.arms().size() ||
      d.camera.size() != m.cameras().size())
    return false;
  for (std::size_t i = 0; i < d.arm.size(); ++i) {
    const int n = m.arms()[i].joints;
    if (d.arm[i].bJe.cols() != n || d.arm[i].J.cols() != n || d.arm[i].Jt.cols() != m.dof() ||
        d.arm[i].joint_axis.cols() != n)
      return false;
  }
  for (const auto& c : d.camera)
    if (c.J.cols() != m.dof()) return false;
  return true;
}

// Twist Jacobian (6 x 6 vehicle block) of a frame fixed on the vehicle at v r_vc, projected on <w>.
void vehicleFixedBlock(const Matrix3& wRv, const Vector3& v_r, Eigen::Ref<Eigen::MatrixXd> block) noexcept {
  block.topLeftCorner<3, 3>() = wRv;
  block.topRightCorner<3, 3>().noalias() = -wRv * skew(v_r);
  block.bottomLeftCorner<3, 3>().setZero();
  block.bottomRightCorner<3, 3>() = wRv;
}

}  // namespace

Status updateKinematics(const UvmsModel& model, UvmsData& d) noexcept {
  if (!sizesMatch(model, d)) {
    if (d.Jv.cols() == model.dof() && d.arm.size() == model.arms().size()) zeroOutputs(d);
    return Status::SizeMismatch;
  }
  if (!d.state.q.allFinite() || !d.state.wTv.matrix().allFinite()) {
    zeroOutputs(d);
    return Status::NonFiniteInput;
  }
  const Isometry& wTv = d.state.wTv;
  d.wRv = wTv.linear();
  const Matrix3& wRv = d.wRv;
  const int vc = model.vehicleColumn();

  d.Jv.setZero();
  d.Jv.block<3, 3>(0, vc) = wRv;
  d.Jv.block<3, 3>(3, vc + 3) = wRv;

  for (std::size_t i = 0; i < d.arm.size(); ++i) {
    const ArmModel& am = model.arms()[i];
    ArmData& ad = d.arm[i];
    const int n = am.joints;
    // Forward kinematics in <b> from the precomputed segment data.
    Isometry T = Isometry::Identity();
    for (int j = 0; j < n; ++j) {
      const Vector3 o = am.seg_origin.col(j);
      const Vector3 ax = am.seg_axis.col(j);
      ad.joint_origin.col(j) = T * o;
      ad.joint_axis.col(j) = T.linear() * ax;
      Isometry P = Isometry::Identity();
      P.linear() = Eigen::AngleAxisd(d.state.q[am.column + j], ax).toRotationMatrix();
      P.translation() = o - P.linear() * o;
      T = T * P * am.seg_tip[static_cast<std::size_t>(j)];
    }
    ad.bTe = T;
    const Vector3 pe = T.translation();
    for (int j = 0; j < n; ++j) {
      const Vector3 z = ad.joint_axis.col(j);
      const Vector3 p = ad.joint_origin.col(j);
      ad.bJe.block<3, 1>(0, j) = z.cross(pe - p);
      ad.bJe.block<3, 1>(3, j) = z;
    }
    ad.wTb = wTv * am.vTb;
    ad.wTe = ad.wTb * ad.bTe;
    ad.wTt = ad.wTe * am.eTt;

    // J = R6(wRv) Phi(v r_et) R6(vRb) bJe, column by column with fixed-size vectors.
    const Matrix3& vRb = am.vTb.linear();
    const Matrix3 vRe = vRb * ad.bTe.linear();
    const Vector3 v_r_et = vRe * am.eTt.translation();
    for (int j = 0; j < n; ++j) {
      const Vector3 va = vRb * ad.bJe.block<3, 1>(3, j);
      const Vector3 vl = vRb * ad.bJe.block<3, 1>(0, j) + va.cross(v_r_et);  // l - r x a
      ad.J.block<3, 1>(0, j) = wRv * vl;
      ad.J.block<3, 1>(3, j) = wRv * va;
    }
    // S = R6(wRv) Phi(v r_vt).
    const Vector3 v_r_vt = (am.vTb * ad.bTe * am.eTt).translation();
    vehicleFixedBlock(wRv, v_r_vt, ad.S);
    ad.Jt.setZero();
    ad.Jt.middleCols(am.column, n) = ad.J;
    ad.Jt.middleCols<6>(vc) = ad.S;
  }

  for (std::size_t k = 0; k < d.camera.size(); ++k) {
    const CameraModel& cm = model.cameras()[k];
    CameraData& cd = d.camera[k];
    cd.wTc = wTv * cm.vTc;
    cd.J.setZero();
    vehicleFixedBlock(wRv, cm.vTc.translation(), cd.J.middleCols<6>(vc));
  }
  return Status::Ok;
}

Status updateKinematics(const UvmsModel& model, const UvmsState& state, UvmsData& data) noexcept {
  if (state.q.size() != model.nq() || data.state.q.size() != model.nq()) {
    if (data.Jv.cols() == model.dof() && data.arm.size() == model.arms().size()) zeroOutputs(data);
    return Status::SizeMismatch;
  }
  data.state.q = state.q;  // same size: no allocation
  data.state.wTv = state.wTv;
  return updateKinematics(model, data);
}

Status vehiclePointJacobian(const UvmsModel& model, const UvmsData& data, const Vector3& v_r_vc,
                            MatrixRef out) noexcept {
  if (out.rows() != 3 || out.cols() != model.dof() || data.Jv.cols() != model.dof())
    return Status::SizeMismatch;
  out.setZero();
  if (!v_r_vc.allFinite()) return Status::NonFiniteInput;
  const int vc = model.vehicleColumn();
  out.block<3, 3>(0, vc) = data.wRv;
  out.block<3, 3>(0, vc + 3).noalias() = -data.wRv * skew(v_r_vc);
  return Status::Ok;
}

Vector6 closedChainError(const UvmsData& data) noexcept {
  if (data.arm.size() < 2) return Vector6::Zero();
  const Isometry& a = data.arm[0].wTt;
  const Isometry& b = data.arm[1].wTt;
  Vector6 e;
  e.head<3>() = a.translation() - b.translation();
  e.tail<3>() = versorLemma(b.linear(), a.linear());
  return e;
}

Status integrate(const UvmsModel& model, UvmsState& state, ConstVectorRef ydot, double dt) noexcept {
  if (ydot.size() != model.dof() || state.q.size() != model.nq()) return Status::SizeMismatch;
  if (!ydot.allFinite() || !std::isfinite(dt) || !state.q.allFinite() || !state.wTv.matrix().allFinite())
    return Status::NonFiniteInput;
  if (dt < 0.0) return Status::InvalidArgument;
  const int nq = model.nq();
  state.q.noalias() += dt * ydot.head(nq);
  const Matrix3 R = state.wTv.linear();
  const Vector3 nu = ydot.segment<3>(nq);
  const Vector3 omega = ydot.segment<3>(nq + 3);
  state.wTv.translation() += R * nu * dt;
  state.wTv.linear() = reorthonormalize(R * expSO3(omega * dt));
  return Status::Ok;
}

}  // namespace uvms
