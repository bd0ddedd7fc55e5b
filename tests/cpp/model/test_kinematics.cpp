// Every Jacobian of UvmsData against central finite differences of the pose (vehicle attitude
// perturbed through the exponential map), allocation-freedom of the cycle, integration, and the
// shipped configurations.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <sstream>

#include "support/alloc_counter.hpp"
#include "uvms/model/lie.hpp"
#include "uvms/model/uvms_model.hpp"

namespace {
using namespace uvms;
const std::string kSingle = std::string(UVMS_SOURCE_DIR) + "/config/vehicle_single.yaml";
const std::string kDual = std::string(UVMS_SOURCE_DIR) + "/config/vehicle_dual.yaml";
constexpr double kPi = 3.14159265358979323846;

UvmsState randomState(const UvmsModel& m, std::mt19937& g) {
  UvmsState s(m);
  const Vector lo = m.qMin(), hi = m.qMax();
  for (int i = 0; i < m.nq(); ++i) s.q[i] = std::uniform_real_distribution<double>(lo[i], hi[i])(g);
  std::normal_distribution<double> n;
  s.wTv = Isometry::Identity();
  s.wTv.linear() = expSO3(Vector3(n(g), n(g), n(g)));
  s.wTv.translation() = Vector3(n(g), n(g), n(g)) * 5.0;
  return s;
}

// Perturb the state along column k of ydot by eps (exactly what integrate does for one coordinate).
UvmsState perturbed(const UvmsModel& m, const UvmsState& s, int k, double eps) {
  UvmsState p = s;
  const int vc = m.vehicleColumn();
  if (k < vc) {
    p.q[k] += eps;
  } else if (k < vc + 3) {
    p.wTv.translation() += s.wTv.linear() * Vector3::Unit(k - vc) * eps;
  } else {
    p.wTv.linear() = s.wTv.linear() * expSO3(Vector3::Unit(k - vc - 3) * eps);
  }
  return p;
}

// Central finite-difference twist Jacobian (6 x dof, [lin; ang] on <w>) of a pose function.
Matrix fdTwistJacobian(const UvmsModel& m, const UvmsState& s,
                       const std::function<Isometry(const UvmsData&)>& pose) {
  const double h = 1e-6;
  Matrix J(6, m.dof());
  UvmsData d(m);
  for (int k = 0; k < m.dof(); ++k) {
    EXPECT_EQ(updateKinematics(m, perturbed(m, s, k, h), d), Status::Ok);
    const Isometry Tp = pose(d);
    EXPECT_EQ(updateKinematics(m, perturbed(m, s, k, -h), d), Status::Ok);
    const Isometry Tm = pose(d);
    J.block<3, 1>(0, k) = (Tp.translation() - Tm.translation()) / (2 * h);
    J.block<3, 1>(3, k) = versorLemma(Tm.linear(), Tp.linear()) / (2 * h);
  }
  return J;
}

double relErr(const Matrix& A, const Matrix& ref) {
  return (A - ref).norm() / std::max(ref.norm(), 1e-12);
}

void checkAllJacobians(const UvmsModel& m, int trials, unsigned seed) {
  std::mt19937 g(seed);
  UvmsData d(m);
  double worst = 0.0;
  for (int t = 0; t < trials; ++t) {
    const UvmsState s = randomState(m, g);
    ASSERT_EQ(updateKinematics(m, s, d), Status::Ok);
    // vehicle frame
    const Matrix Jv_fd = fdTwistJacobian(m, s, [](const UvmsData& x) { return x.state.wTv; });
    worst = std::max(worst, relErr(d.Jv, Jv_fd));
    EXPECT_LE(relErr(d.Jv, Jv_fd), 1e-6);
    for (int a = 0; a < m.numArms(); ++a) {
      const auto ai = static_cast<std::size_t>(a);
      const ArmModel& am = m.arm(a);
      // full tool Jacobian [J S] in the arm's and the vehicle's columns
      const Matrix Jt_fd = fdTwistJacobian(m, s, [ai](const UvmsData& x) { return x.arm[ai].wTt; });
      EXPECT_LE(relErr(d.arm[ai].Jt, Jt_fd), 1e-6) << "tool Jacobian of arm " << am.name;
      worst = std::max(worst, relErr(d.arm[ai].Jt, Jt_fd));
      EXPECT_LE(relErr(d.arm[ai].J, Jt_fd.middleCols(am.column, am.joints)), 1e-6);
      EXPECT_LE(relErr(d.arm[ai].S, Jt_fd.middleCols(m.vehicleColumn(), 6)), 1e-6);
      // columns of the other arm are exactly zero
      for (int o = 0; o < m.numArms(); ++o)
        if (o != a) {
          EXPECT_EQ(d.arm[ai].Jt.middleCols(m.arm(o).column, m.arm(o).joints).norm(), 0.0);
        }
      // geometric Jacobian of <e> w.r.t. <b> on <b>: FD of bTe over the arm joints only
      const Matrix be_fd = fdTwistJacobian(m, s, [ai](const UvmsData& x) { return x.arm[ai].bTe; });
      EXPECT_LE(relErr(d.arm[ai].bJe, be_fd.middleCols(am.column, am.joints)), 1e-6);
      EXPECT_LE(be_fd.middleCols(m.vehicleColumn(), 6).norm(), 1e-9);
      // composition wTt = wTv vTb bTe eTt
      EXPECT_LE((d.arm[ai].wTt.matrix() - (s.wTv * am.vTb * d.arm[ai].bTe * am.eTt).matrix()).norm(), 1e-12);
    }
    for (std::size_t c = 0; c < m.cameras().size(); ++c) {
      const Matrix Jc_fd = fdTwistJacobian(m, s, [c](const UvmsData& x) { return x.camera[c].wTc; });
      EXPECT_LE(relErr(d.camera[c].J, Jc_fd), 1e-6) << "camera " << m.cameras()[c].name;
      worst = std::max(worst, relErr(d.camera[c].J, Jc_fd));
    }
    // point Jacobian of an arbitrary vehicle-fixed point
    std::normal_distribution<double> n;
    const Vector3 r(n(g), n(g), n(g));
    Matrix Jp(3, m.dof());
    ASSERT_EQ(vehiclePointJacobian(m, d, r, Jp), Status::Ok);
    const Matrix Jp_fd = fdTwistJacobian(m, s, [r](const UvmsData& x) {
                           Isometry T = Isometry::Identity();
                           T.translation() = x.state.wTv * r;
                           return T;
                         }).topRows(3);
    EXPECT_LE(relErr(Jp, Jp_fd), 1e-6);
  }
  std::ostringstream w;
  w << std::scientific << worst;
  ::testing::Test::RecordProperty("worst_relative_error", w.str());
}

TEST(Kinematics, SingleArmJacobiansMatchFiniteDifferences) {
  checkAllJacobians(UvmsModel::fromYamlFile(kSingle), 25, 21);
}

TEST(Kinematics, DualArmJacobiansMatchFiniteDifferences) {
  checkAllJacobians(UvmsModel::fromYamlFile(kDual), 15, 22);
}

TEST(Kinematics, SFormulaAndInverse) {
  const UvmsModel m = UvmsModel::fromYamlFile(kSingle);
  std::mt19937 g(23);
  UvmsData d(m);
  for (int t = 0; t < 20; ++t) {
    ASSERT_EQ(updateKinematics(m, randomState(m, g), d), Status::Ok);
    const Vector3 v_r_vt = d.state.wTv.inverse() * d.arm[0].wTt.translation();
    EXPECT_LE((d.arm[0].S - R6(d.wRv) * Phi(v_r_vt)).norm(), 1e-12);
    const Matrix6 Sinv = Phi(-v_r_vt) * R6(d.wRv.transpose());
    EXPECT_LE((d.arm[0].S * Sinv - Matrix6::Identity()).norm(), 1e-12);
    const Vector3 v_r_et =
        d.state.wTv.linear().transpose() * (d.arm[0].wTt.translation() - d.arm[0].wTe.translation());
    const Matrix J = R6(d.wRv) * Phi(v_r_et) * R6(m.arm(0).vTb.linear()) * d.arm[0].bJe;
    EXPECT_LE((d.arm[0].J - J).norm(), 1e-12);
  }
}

TEST(Kinematics, NoHeapAllocationInTheCycle) {
  for (const std::string& file : {kSingle, kDual}) {
    const UvmsModel m = UvmsModel::fromYamlFile(file);
    UvmsData d(m);
    UvmsState s(m);
    Matrix Jp(3, m.dof());
    Vector ydot = Vector::Constant(m.dof(), 0.01);
    Status st1 = Status::Ok, st2 = Status::Ok, st3 = Status::Ok, st4 = Status::Ok;
    Vector6 cc = Vector6::Zero();
    {
      uvms::testing::AllocationCounter c;
      for (int k = 0; k < 50; ++k) {
        st1 = updateKinematics(m, d);
        st2 = updateKinematics(m, s, d);
        st3 = vehiclePointJacobian(m, d, Vector3(0.1, 0.2, 0.3), Jp);
        st4 = integrate(m, s, ydot, 0.01);
        cc += closedChainError(d);
      }
      EXPECT_EQ(c.count(), 0u) << file;
    }
    EXPECT_EQ(st1, Status::Ok);
    EXPECT_EQ(st2, Status::Ok);
    EXPECT_EQ(st3, Status::Ok);
    EXPECT_EQ(st4, Status::Ok);
    EXPECT_TRUE(cc.allFinite());
  }
}

TEST(Kinematics, BadInputGivesErrorAndZeroOutputs) {
  const UvmsModel m = UvmsModel::fromYamlFile(kSingle);
  UvmsData d(m);
  ASSERT_EQ(updateKinematics(m, d), Status::Ok);
  ASSERT_GT(d.arm[0].Jt.norm(), 0.0);
  d.state.q[3] = std::nan("");
  {
    uvms::testing::AllocationCounter c;
    EXPECT_EQ(updateKinematics(m, d), Status::NonFiniteInput);
    EXPECT_EQ(c.count(), 0u);
  }
  EXPECT_EQ(d.arm[0].Jt.norm(), 0.0);
  EXPECT_EQ(d.arm[0].J.norm(), 0.0);
  EXPECT_EQ(d.camera[0].J.norm(), 0.0);
  EXPECT_EQ(d.Jv.norm(), 0.0);
  UvmsState s(m);
  s.wTv.translation().x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(updateKinematics(m, s, d), Status::NonFiniteInput);
  UvmsState wrong(m);
  wrong.q.resize(3);
  EXPECT_EQ(updateKinematics(m, wrong, d), Status::SizeMismatch);
  Matrix Jp(2, m.dof());
  EXPECT_EQ(vehiclePointJacobian(m, d, Vector3::Zero(), Jp), Status::SizeMismatch);

  // integrate: bad ydot / dt leave the state untouched
  UvmsState s0(m);
  UvmsState s1 = s0;
  Vector ydot = Vector::Ones(m.dof());
  ydot[2] = std::nan("");
  EXPECT_EQ(integrate(m, s1, ydot, 0.01), Status::NonFiniteInput);
  EXPECT_EQ(integrate(m, s1, Vector::Ones(m.dof()), std::nan("")), Status::NonFiniteInput);
  EXPECT_EQ(integrate(m, s1, Vector::Ones(m.dof()), -0.01), Status::InvalidArgument);
  EXPECT_EQ(integrate(m, s1, Vector::Ones(m.dof() - 1), 0.01), Status::SizeMismatch);
  EXPECT_EQ(s1.q, s0.q);
  EXPECT_EQ(s1.wTv.matrix(), s0.wTv.matrix());
}

TEST(Integration, StepFollowsSectionFour) {
  const UvmsModel m = UvmsModel::fromYamlFile(kSingle);
  std::mt19937 g(31);
  std::normal_distribution<double> n;
  for (int t = 0; t < 20; ++t) {
    UvmsState s = randomState(m, g);
    const UvmsState s0 = s;
    Vector ydot(m.dof());
    for (int i = 0; i < m.dof(); ++i) ydot[i] = n(g);
    const double dt = 0.01;
    ASSERT_EQ(integrate(m, s, ydot, dt), Status::Ok);
    const int vc = m.vehicleColumn();
    EXPECT_LE((s.q - (s0.q + ydot.head(vc) * dt)).norm(), 1e-15);
    EXPECT_LE(
        (s.wTv.translation() - (s0.wTv.translation() + s0.wTv.linear() * ydot.segment<3>(vc) * dt)).norm(),
        1e-14);
    EXPECT_LE((s.wTv.linear() - s0.wTv.linear() * expSO3(ydot.segment<3>(vc + 3) * dt)).norm(), 1e-14);
  }
}

TEST(Integration, ConstantBodyRateIsExactAndOrthonormalOverLongRuns) {
  const UvmsModel m = UvmsModel::fromYamlFile(kSingle);
  UvmsState s(m);
  const Isometry T0 = s.wTv;
  Vector ydot = Vector::Zero(m.dof());
  ydot.tail<3>() = Vector3(0.3, -0.2, 0.5);
  const double dt = 0.001;
  const int steps = 100000;  // 100 s
  for (int k = 0; k < steps; ++k) ASSERT_EQ(integrate(m, s, ydot, dt), Status::Ok);
  const Matrix3 R = s.wTv.linear();
  EXPECT_LE((R * R.transpose() - Matrix3::Identity()).norm(), 1e-13);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-13);
  EXPECT_LE((R - T0.linear() * expSO3(ydot.tail<3>() * (steps * dt))).norm(), 1e-9);
  EXPECT_LE((s.wTv.translation() - T0.translation()).norm(), 0.0);
}

TEST(Integration, ToolMotionMatchesJacobianAndConvergesFirstOrder) {
  // x(t+dt) - x(t) = Jt ydot dt + O(dt^2): the one-step residual shrinks by 4 when dt halves...
  const UvmsModel m = UvmsModel::fromYamlFile(kSingle);
  std::mt19937 g(41);
  std::normal_distribution<double> n;
  UvmsData d0(m), d1(m);
  for (int t = 0; t < 10; ++t) {
    const UvmsState s0 = randomState(m, g);
    Vector ydot(m.dof());
    for (int i = 0; i < m.dof(); ++i) ydot[i] = 0.3 * n(g);
    ASSERT_EQ(updateKinematics(m, s0, d0), Status::Ok);
    const Vector6 pred = d0.arm[0].Jt * ydot;
    double prev = 0.0;
    for (double dt : {1e-2, 5e-3, 2.5e-3}) {
      UvmsState s = s0;
      ASSERT_EQ(integrate(m, s, ydot, dt), Status::Ok);
      ASSERT_EQ(updateKinematics(m, s, d1), Status::Ok);
      Vector6 dx = cartesianError(d0.arm[0].wTt, d1.arm[0].wTt);
      const double res = (dx - pred * dt).norm();
      EXPECT_LE(res, 2.0 * dt * dt * (1.0 + ydot.squaredNorm()));
      if (prev > 0.0) {
        EXPECT_NEAR(res / prev, 0.25, 0.05);
      }
      prev = res;
    }
    // ...and a fixed horizon converges at first order (error halves when dt halves).
    double prevErr = 0.0;
    UvmsState ref = s0;
    for (int k = 0; k < 4000; ++k) ASSERT_EQ(integrate(m, ref, ydot, 1e-4 / 4), Status::Ok);
    ASSERT_EQ(updateKinematics(m, ref, d1), Status::Ok);
    const Isometry Tref = d1.arm[0].wTt;
    for (double dt : {1e-2, 5e-3}) {
      UvmsState s = s0;
      const int steps = static_cast<int>(std::lround(0.1 / dt));
      for (int k = 0; k < steps; ++k) ASSERT_EQ(integrate(m, s, ydot, dt), Status::Ok);
      ASSERT_EQ(updateKinematics(m, s, d1), Status::Ok);
      const double err = cartesianError(d1.arm[0].wTt, Tref).norm();
      if (prevErr > 0.0) {
        EXPECT_NEAR(err / prevErr, 0.5, 0.1);
      }
      prevErr = err;
    }
  }
}

TEST(ShippedConfig, SingleVehicleStart) {
  const UvmsModel m = UvmsModel::fromYamlFile(kSingle);
  ASSERT_EQ(m.numArms(), 1);
  EXPECT_EQ(m.dof(), 13);
  EXPECT_EQ(m.vehicleColumn(), 7);
  UvmsData d(m);
  ASSERT_EQ(updateKinematics(m, d), Status::Ok);
  // object (tool frame) at the world origin and world-aligned, vehicle level
  EXPECT_LE(d.arm[0].wTt.translation().norm(), 1e-12);
  EXPECT_LE((d.arm[0].wTt.linear() - Matrix3::Identity()).norm(), 1e-12);
  EXPECT_LE((d.wRv - Matrix3::Identity()).norm(), 0.0);
  // arm below and in front of the vehicle, gripper pointing forward and down
  const Vector3 v_r_vt = d.state.wTv.inverse() * d.arm[0].wTt.translation();
  EXPECT_GT(v_r_vt.x(), 0.75);
  EXPECT_GT(v_r_vt.z(), 0.5);
  const Vector3 approach = d.wRv.transpose() * d.arm[0].wTe.linear().col(2);
  EXPECT_GT(approach.x(), 0.0);
  EXPECT_GT(approach.z(), 0.0);
  // good manipulability at q0: well conditioned 6x7 Jacobian, margins to the joint limits
  Eigen::JacobiSVD<Matrix> svd(d.arm[0].bJe);
  EXPECT_GT(svd.singularValues().minCoeff(), 0.15);
  EXPECT_GT(std::sqrt((d.arm[0].bJe * d.arm[0].bJe.transpose()).determinant()), 0.1);
  EXPECT_GT((m.qMax() - m.q0()).minCoeff(), 0.8);
  EXPECT_GT((m.q0() - m.qMin()).minCoeff(), 0.8);
  // cameras: transport looks forward, positioning looks down
  const int tr = m.cameraIndex("transport"), po = m.cameraIndex("positioning");
  ASSERT_GE(tr, 0);
  ASSERT_GE(po, 0);
  EXPECT_LE((m.cameras()[static_cast<std::size_t>(tr)].vTc.linear().col(2) - Vector3::UnitX()).norm(), 1e-12);
  EXPECT_LE((m.cameras()[static_cast<std::size_t>(po)].vTc.linear().col(2) - Vector3::UnitZ()).norm(), 1e-12);
  EXPECT_EQ(m.cameraIndex("nosuch"), -1);
  EXPECT_EQ(m.armIndex("a"), 0);
  // dynamics and a fully actuated thruster layout are present
  ASSERT_TRUE(m.hasDynamics());
  EXPECT_GT(m.dynamics().buoyancy, m.dynamics().weight);
  EXPECT_LT(m.dynamics().centre_of_buoyancy.z(), m.dynamics().centre_of_gravity.z());  // B above G (NED)
  EXPECT_EQ(m.thrusters().size(), 8u);
}

TEST(ShippedConfig, VehiclePoseForToolPose) {
  const UvmsModel m = UvmsModel::fromYamlFile(kSingle);
  // the shipped start is exactly the pose that puts the object at the world origin
  const Isometry wTv = vehiclePoseForToolPose(m, m.q0(), Isometry::Identity());
  EXPECT_LE((wTv.matrix() - m.startPose().matrix()).norm(), 1e-12);
  std::mt19937 g(51);
  UvmsData d(m);
  for (int t = 0; t < 10; ++t) {
    const UvmsState s = randomState(m, g);
    const Isometry goal = makeTransform(Vector3(8, 5, 1), Vector3(0.5236, 0, 0.1 * t));
    UvmsState placed = s;
    placed.wTv = vehiclePoseForToolPose(m, s.q, goal);
    ASSERT_EQ(updateKinematics(m, placed, d), Status::Ok);
    EXPECT_LE((d.arm[0].wTt.matrix() - goal.matrix()).norm(), 1e-12);
  }
  EXPECT_THROW(vehiclePoseForToolPose(m, Vector::Zero(3), Isometry::Identity()), std::invalid_argument);
  EXPECT_THROW(vehiclePoseForToolPose(m, m.q0(), Isometry::Identity(), 1), std::invalid_argument);
}

TEST(ShippedConfig, DualArmHoldsOneMetreBar) {
  const UvmsModel m = UvmsModel::fromYamlFile(kDual);
  ASSERT_EQ(m.numArms(), 2);
  EXPECT_EQ(m.dof(), 20);
  EXPECT_EQ(m.arm(1).column, 7);
  UvmsData d(m);
  ASSERT_EQ(updateKinematics(m, d), Status::Ok);
  EXPECT_LE(closedChainError(d).norm(), 1e-12);
  EXPECT_LE(d.arm[0].wTt.translation().norm(), 1e-12);
  EXPECT_LE((d.arm[0].wTt.linear() - Matrix3::Identity()).norm(), 1e-12);
  // grasp points (0.15 m along each approach axis) are the bar ends, 1 m apart, object at the middle
  const Vector3 ga = d.arm[0].wTe * Vector3(0, 0, 0.15), gb = d.arm[1].wTe * Vector3(0, 0, 0.15);
  EXPECT_NEAR((ga - gb).norm(), 1.0, 1e-12);
  EXPECT_LE((0.5 * (ga + gb) - d.arm[0].wTt.translation()).norm(), 1e-12);
  // a rigid object: any motion with Ja qa = Jb qb keeps the closed chain (first order)
  Matrix K(6, 20);
  K << d.arm[0].J, -d.arm[1].J, Matrix::Zero(6, 6);
  Eigen::FullPivLU<Matrix> lu(K);
  const Matrix N = lu.kernel();
  ASSERT_EQ(N.cols(), 14);
  UvmsState s = d.state;
  const Vector ydot = N.col(0) / N.col(0).norm() + N.col(5) / N.col(5).norm();
  for (int k = 0; k < 100; ++k) {
    ASSERT_EQ(updateKinematics(m, s, d), Status::Ok);
    Matrix Kk(6, 20);
    Kk << d.arm[0].J, -d.arm[1].J, Matrix::Zero(6, 6);
    Eigen::FullPivLU<Matrix> luk(Kk);
    const Matrix Nk = luk.kernel();
    // project the direction on the current kernel to stay on the constraint manifold
    const Vector y = Nk * (Nk.transpose() * Nk).ldlt().solve(Nk.transpose() * ydot);
    ASSERT_EQ(integrate(m, s, 0.1 * y, 0.001), Status::Ok);
  }
  ASSERT_EQ(updateKinematics(m, s, d), Status::Ok);
  EXPECT_LE(closedChainError(d).norm(), 1e-5);
  EXPECT_GT((s.q - m.q0()).norm(), 1e-3);
}

TEST(ShippedConfig, ObjectFrameThroughEachArmIsConsistentWhenDriftIntroduced) {
  const UvmsModel m = UvmsModel::fromYamlFile(kDual);
  UvmsState s(m);
  s.q[2] += 0.01;  // move arm a only: the two object estimates separate
  UvmsData d(m);
  ASSERT_EQ(updateKinematics(m, s, d), Status::Ok);
  const Vector6 e = closedChainError(d);
  EXPECT_GT(e.norm(), 1e-4);
  EXPECT_LE((e.head<3>() - (d.arm[0].wTt.translation() - d.arm[1].wTt.translation())).norm(), 1e-15);
  EXPECT_LE((expSO3(e.tail<3>()) * d.arm[1].wTt.linear() - d.arm[0].wTt.linear()).norm(), 1e-12);
  (void)kPi;
}

}  // namespace
