// Every task Jacobian equals central finite differences of its task value at random configurations
// (relative error <= 1e-6), for the single-arm and the dual-arm vehicle (algorithm.md 5, 6).
#include <gtest/gtest.h>

#include <functional>

#include "helpers.hpp"
#include "uvms/tasks/catalogue.hpp"

namespace uvms::testing {
namespace {

using namespace uvms::tasks;

constexpr double kH = 1e-6;
constexpr double kTol = 1e-6;
constexpr int kSamples = 25;

struct Eval {
  UvmsData data;
  TaskOutput out;
};

// Runs kinematics + task at state s; returns false on a non-ok status.
bool evalAt(const UvmsModel& m, Task& t, const TaskContext& ctx, const UvmsState& s, Eval& e) {
  if (!ok(updateKinematics(m, s, e.data))) return false;
  return ok(t.update(m, e.data, ctx, e.out));
}

using Coords = std::function<Vector(const UvmsData&, const TaskOutput&)>;
using AngularFrames = std::function<std::vector<Matrix3>(const UvmsData&)>;

// Central FD Jacobian: the rows of `coords` (differentiated directly), then 3 rows with the weighted sum
// sum_i signs[i] * omega_i of the angular velocities of `frames` (from log(R(+h) R(-h)^T) / 2h).
Matrix fdJacobian(const UvmsModel& m, Task& t, const TaskContext& ctx, const UvmsState& s,
                  const Coords& coords, const AngularFrames& frames, const std::vector<double>& signs,
                  Eval& e) {
  const int dof = m.dof();
  Matrix Jfd;
  for (int k = 0; k < dof; ++k) {
    EXPECT_TRUE(evalAt(m, t, ctx, perturbed(m, s, k, kH), e));
    const Vector cp = coords ? coords(e.data, e.out) : Vector();
    const std::vector<Matrix3> Rp = frames ? frames(e.data) : std::vector<Matrix3>();
    EXPECT_TRUE(evalAt(m, t, ctx, perturbed(m, s, k, -kH), e));
    const Vector cm = coords ? coords(e.data, e.out) : Vector();
    const std::vector<Matrix3> Rm = frames ? frames(e.data) : std::vector<Matrix3>();
    const int rows = static_cast<int>(cp.size()) + (Rp.empty() ? 0 : 3);
    if (k == 0) Jfd.setZero(rows, dof);
    if (cp.size() > 0) Jfd.col(k).head(cp.size()) = (cp - cm) / (2 * kH);
    if (!Rp.empty()) {
      Vector3 w = Vector3::Zero();
      for (std::size_t i = 0; i < Rp.size(); ++i)
        w += signs[i] * logSO3(Rp[i] * Rm[i].transpose()) / (2 * kH);
      Jfd.col(k).tail<3>() = w;
    }
  }
  return Jfd;
}

Coords valueCoords() {
  return [](const UvmsData&, const TaskOutput& o) { return Vector(o.value); };
}

class JacobianTest : public ::testing::Test {
 protected:
  void SetUp() override {
    single = UvmsModel::fromYamlFile(configPath("vehicle_single.yaml"));
    dual = UvmsModel::fromYamlFile(configPath("vehicle_dual.yaml"));
  }
  // Checks J against FD of the task value at kSamples random states and goals; returns the worst error.
  double check(const UvmsModel& m, Task& t, const Coords& coords, const AngularFrames& frames = nullptr,
               const std::vector<double>& signs = {},
               const std::function<void(TaskContext&)>& setup = nullptr, int rowsFromJ = -1) {
    std::mt19937 rng(1234 + static_cast<unsigned>(t.rows()));
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Eval e{UvmsData(m), t.makeOutput()};
    double worst = 0.0;
    int informative = 0;
    for (int n = 0; n < kSamples; ++n) {
      const UvmsState s = randomState(m, rng);
      TaskContext ctx;
      // A goal a few metres from the vehicle, generic orientation.
      ctx.wTg = makeTransform(s.wTv.translation() + Vector3(3 * u(rng), 3 * u(rng), 2 + u(rng)),
                              Vector3(u(rng), u(rng), 3 * u(rng)));
      if (setup) setup(ctx);
      EXPECT_TRUE(evalAt(m, t, ctx, s, e));
      Matrix J = e.out.J;
      if (rowsFromJ >= 0) J = J.topRows(rowsFromJ);
      const Matrix Jfd = fdJacobian(m, t, ctx, s, coords, frames, signs, e);
      EXPECT_EQ(Jfd.rows(), J.rows());
      if (Jfd.rows() != J.rows()) return 1.0;
      if (J.norm() > 1e-3) ++informative;
      const double err = relErr(Jfd, J);
      worst = std::max(worst, err);
      EXPECT_LE(err, kTol) << t.name() << " sample " << n << "\nJ=\n" << J << "\nJfd=\n" << Jfd;
    }
    EXPECT_GE(informative, kSamples / 2) << "most samples must have a non-trivial Jacobian";
    return worst;
  }
  UvmsModel single, dual;
};

TEST_F(JacobianTest, JointLimitsBothArms) {
  for (const UvmsModel* m : {&single, &dual})
    for (int a = 0; a < m->numArms(); ++a) {
      JointLimitsParams p;
      p.arm = a;
      auto t = makeJointLimits("jl", *m, p);
      check(*m, *t, valueCoords());
    }
}

TEST_F(JacobianTest, ManipulabilityFullAndPosition) {
  for (const UvmsModel* m : {&single, &dual})
    for (int a = 0; a < m->numArms(); ++a)
      for (auto v : {ManipulabilityParams::Variant::Full, ManipulabilityParams::Variant::Position}) {
        ManipulabilityParams p;
        p.arm = a;
        p.variant = v;
        auto t = makeManipulability("man", *m, p);
        check(*m, *t, valueCoords());
      }
}

TEST_F(JacobianTest, HorizontalAttitude) {
  auto t = makeHorizontalAttitude("ha", single, {});
  check(single, *t, valueCoords());
}

TEST_F(JacobianTest, CameraCentringTransportStaticGoal) {
  CameraCentringParams p;
  p.camera = "transport";
  auto t = makeCameraCentring("cct", "camera_centring_transport", single, p);
  ASSERT_EQ(t->rows(), 1);
  check(single, *t, valueCoords());
}

TEST_F(JacobianTest, CameraCentringPositioningGoalAndMovingObject) {
  for (const UvmsModel* m : {&single, &dual}) {
    CameraCentringParams p;
    p.camera = "positioning";
    auto t = makeCameraCentring("ccp", "camera_centring_positioning", *m, p);
    ASSERT_EQ(t->rows(), 2);
    check(*m, *t, valueCoords());
    // The object row really depends on the arm joints (moving target).
    UvmsData d(*m);
    UvmsState s(*m);
    ASSERT_TRUE(ok(updateKinematics(*m, s, d)));
    TaskOutput o = t->makeOutput();
    TaskContext ctx;
    ctx.wTg = makeTransform(s.wTv.translation() + Vector3(1, 1, 3), Vector3::Zero());
    ASSERT_TRUE(ok(t->update(*m, d, ctx, o)));
    EXPECT_GT(o.J.row(1).head(m->nq()).norm(), 1e-3);
    EXPECT_EQ(o.J.row(0).head(m->nq()).norm(), 0.0);
  }
}

TEST_F(JacobianTest, CameraHeightDistance) {
  CameraHeightDistanceParams p;
  p.camera = "positioning";
  auto t = makeCameraHeightDistance("pcdh", single, p);
  check(single, *t, valueCoords());
}

TEST_F(JacobianTest, VehicleDistanceStaticPartners) {
  VehicleDistanceParams p;
  p.partners = 2;
  auto t = makeVehicleDistance("vvd", single, p);
  check(single, *t, valueCoords(), nullptr, {}, [](TaskContext& c) {
    c.num_partners = 2;
    c.partner_position[0] = Vector3(1.0, -2.0, 3.0);
    c.partner_position[1] = Vector3(-4.0, 2.5, 1.0);
  });
}

TEST_F(JacobianTest, ObjectPoseSingleArm) {
  auto t = makeObjectPose("obj", single, {});
  check(
      single, *t, [](const UvmsData&, const TaskOutput& o) { return Vector(o.value.head<3>()); },
      [](const UvmsData& d) { return std::vector<Matrix3>{d.arm[0].wTt.linear()}; }, {1.0});
}

TEST_F(JacobianTest, ObjectPoseDualArmAverage) {
  // [Ja/2 Jb/2 S_o]: the position rows are the derivative of the mean object position, the angular
  // rows the mean angular velocity of the two object frames (identical while the grasp holds).
  auto t = makeObjectPose("obj", dual, {});
  check(
      dual, *t, [](const UvmsData&, const TaskOutput& o) { return Vector(o.value.head<3>()); },
      [](const UvmsData& d) {
        return std::vector<Matrix3>{d.arm[0].wTt.linear(), d.arm[1].wTt.linear()};
      },
      {0.5, 0.5});
}

TEST_F(JacobianTest, RigidGraspArmColumns) {
  // [Ja -Jb 0]: arm columns are the derivative of the relative object twist through arm a minus arm b.
  auto t = makeRigidGrasp("rg", dual, {});
  std::mt19937 rng(7);
  Eval e{UvmsData(dual), t->makeOutput()};
  for (int n = 0; n < kSamples; ++n) {
    const UvmsState s = randomState(dual, rng);
    TaskContext ctx;
    ASSERT_TRUE(evalAt(dual, *t, ctx, s, e));
    const Matrix J = e.out.J;
    const Matrix Jfd = fdJacobian(
        dual, *t, ctx, s,
        [](const UvmsData& d, const TaskOutput&) {
          return Vector(d.arm[0].wTt.translation() - d.arm[1].wTt.translation());
        },
        [](const UvmsData& d) {
          return std::vector<Matrix3>{d.arm[0].wTt.linear(), d.arm[1].wTt.linear()};
        },
        {1.0, -1.0}, e);
    const int nq = dual.nq();
    EXPECT_LE(relErr(Jfd.leftCols(nq), J.leftCols(nq)), kTol) << "sample " << n;
    EXPECT_EQ(J.rightCols<6>().norm(), 0.0);
  }
  // At the closed-chain start posture the vehicle really cancels: the FD vehicle columns vanish.
  UvmsState s0(dual);
  TaskContext ctx;
  ASSERT_TRUE(evalAt(dual, *t, ctx, s0, e));
  const Matrix Jfd = fdJacobian(
      dual, *t, ctx, s0,
      [](const UvmsData& d, const TaskOutput&) {
        return Vector(d.arm[0].wTt.translation() - d.arm[1].wTt.translation());
      },
      [](const UvmsData& d) {
        return std::vector<Matrix3>{d.arm[0].wTt.linear(), d.arm[1].wTt.linear()};
      },
      {1.0, -1.0}, e);
  EXPECT_LE(Jfd.rightCols<6>().norm(), 1e-8);
  EXPECT_LE(e.out.value.norm(), 1e-9) << "start posture must close the chain";
}

TEST_F(JacobianTest, VehicleMotionMinimalityIsVehicleIdentity) {
  for (bool lin : {false, true}) {
    VehicleMotionMinimalityParams p;
    p.linear_only = lin;
    auto t = makeVehicleMotionMinimality("vmm", single, p);
    UvmsData d(single);
    ASSERT_TRUE(ok(updateKinematics(single, UvmsState(single), d)));
    TaskOutput o = t->makeOutput();
    ASSERT_TRUE(ok(t->update(single, d, TaskContext{}, o)));
    Matrix expect = Matrix::Zero(lin ? 3 : 6, single.dof());
    expect.block(0, single.vehicleColumn(), lin ? 3 : 6, lin ? 3 : 6).setIdentity();
    EXPECT_EQ((o.J - expect).norm(), 0.0);
    EXPECT_EQ(o.reference.norm(), 0.0);
    EXPECT_EQ(o.activation, Vector::Ones(lin ? 3 : 6));
  }
}

}  // namespace
}  // namespace uvms::testing
