// Activation and target behaviour of the catalogue (algorithm.md 3.1, 5), masks, non-finite inputs and
// the allocation-free update of every task.
#include <gtest/gtest.h>

#include "helpers.hpp"
#include "support/alloc_counter.hpp"
#include "uvms/icat/bells.hpp"
#include "uvms/tasks/catalogue.hpp"

namespace uvms::testing {
namespace {

using namespace uvms::tasks;

class Behaviour : public ::testing::Test {
 protected:
  void SetUp() override {
    m = UvmsModel::fromYamlFile(configPath("vehicle_single.yaml"));
    dual = UvmsModel::fromYamlFile(configPath("vehicle_dual.yaml"));
    d = UvmsData(m);
    s = UvmsState(m);
  }
  TaskOutput run(Task& t, const UvmsState& st, const TaskContext& ctx = TaskContext{}) {
    TaskOutput o = t.makeOutput();
    EXPECT_TRUE(ok(updateKinematics(m, st, d)));
    EXPECT_TRUE(ok(t.update(m, d, ctx, o)));
    return o;
  }
  UvmsModel m, dual;
  UvmsData d;
  UvmsState s;
};

TEST_F(Behaviour, JointLimitsBandsTargetsAndSaturation) {
  JointLimitsParams p;  // margin 0.05, band 0.25, gain 1, sat 0.5
  auto t = makeJointLimits("jl", m, p);
  const double qmin = m.arm(0).q_min(1), qmax = m.arm(0).q_max(1);
  const double lo = qmin + 0.05, hi = qmax - 0.05;
  UvmsState st = s;
  st.q(1) = lo;  // exactly at the soft bound: fully active, pushed to lo + band
  TaskOutput o = run(*t, st);
  EXPECT_DOUBLE_EQ(o.activation(1), 1.0);
  EXPECT_NEAR(o.reference(1), 0.25, 1e-12);
  EXPECT_NEAR(o.error(1), 0.25, 1e-12);
  st.q(1) = lo + 0.125;  // mid band
  o = run(*t, st);
  EXPECT_NEAR(o.activation(1), 0.5, 1e-12);
  EXPECT_NEAR(o.reference(1), 0.125, 1e-12);
  st.q(1) = lo + 0.25 + 1e-9;  // band left: inactive, no reference
  o = run(*t, st);
  EXPECT_EQ(o.activation(1), 0.0);
  EXPECT_EQ(o.reference(1), 0.0);
  st.q(1) = hi - 0.1;  // upper band
  o = run(*t, st);
  EXPECT_NEAR(o.activation(1), icat::incBell(hi - 0.1, hi - 0.25, hi), 1e-12);
  EXPECT_NEAR(o.reference(1), -0.15, 1e-12);
  st.q(1) = qmax - 0.001;  // beyond the soft bound: the reference saturates at 0.5 rad/s
  JointLimitsParams fast = p;
  fast.gain = 10.0;
  auto t2 = makeJointLimits("jl", m, fast);
  o = run(*t2, st);
  EXPECT_DOUBLE_EQ(o.activation(1), 1.0);
  EXPECT_DOUBLE_EQ(o.reference(1), -0.5);
}

TEST_F(Behaviour, HorizontalAttitudeActivationThenTarget) {
  auto t = makeHorizontalAttitude("ha", m, {});
  UvmsState st = s;
  st.wTv.linear() = rpyToRotation(0.15, 0.0, 0.7);
  TaskOutput o = run(*t, st);
  EXPECT_NEAR(o.value(0), 0.15, 1e-12);
  EXPECT_NEAR(o.activation(0), 0.5, 1e-12);
  EXPECT_NEAR(o.reference(0), 0.5 * (0.1 - 0.15), 1e-12);
  st.wTv.linear() = rpyToRotation(0.0, 0.05, 0.0);
  o = run(*t, st);
  EXPECT_EQ(o.activation(0), 0.0);
  EXPECT_EQ(o.reference(0), 0.0);
  st.wTv.linear() = Matrix3::Identity();  // level: Jacobian defined as zero, no NaN
  o = run(*t, st);
  EXPECT_EQ(o.J.norm(), 0.0);
}

TEST_F(Behaviour, CameraCentringConeFromFieldOfView) {
  CameraCentringParams p;
  p.camera = "transport";
  auto t = makeCameraCentring("cct", "camera_centring_transport", m, p);
  ASSERT_TRUE(ok(updateKinematics(m, s, d)));
  const Isometry& wTc = d.camera[static_cast<std::size_t>(m.cameraIndex("transport"))].wTc;
  const double cone = 0.8 * m.cameras()[static_cast<std::size_t>(m.cameraIndex("transport"))].half_fov;
  TaskContext ctx;
  ctx.wTg.translation() = wTc.translation() + 5.0 * wTc.linear().col(2);  // on the optical axis
  TaskOutput o = run(*t, s, ctx);
  EXPECT_NEAR(o.value(0), 0.0, 1e-9);
  EXPECT_EQ(o.activation(0), 0.0);
  // Exactly on the cone: fully active, pushed back to cone - band.
  const Vector3 off = std::cos(cone) * wTc.linear().col(2) + std::sin(cone) * wTc.linear().col(0);
  ctx.wTg.translation() = wTc.translation() + 5.0 * off;
  o = run(*t, s, ctx);
  EXPECT_NEAR(o.value(0), cone, 1e-9);
  EXPECT_NEAR(o.activation(0), 1.0, 1e-9);
  EXPECT_NEAR(o.reference(0), -0.5 * 0.1, 1e-9);
}

TEST_F(Behaviour, CameraHeightDistanceRows) {
  CameraHeightDistanceParams p;
  p.camera = "positioning";
  auto t = makeCameraHeightDistance("pcdh", m, p);
  ASSERT_TRUE(ok(updateKinematics(m, s, d)));
  const Vector3 pc = d.camera[static_cast<std::size_t>(m.cameraIndex("positioning"))].wTc.translation();
  TaskContext ctx;
  ctx.wTg.translation() = pc + Vector3(0.3, 0.4, 0.9);  // 0.9 m below (NED z down), 0.5 m aside
  TaskOutput o = run(*t, s, ctx);
  EXPECT_NEAR(o.value(0), 0.9, 1e-12);
  EXPECT_NEAR(o.activation(0), 0.5, 1e-12);  // DecBell(0.9; 0.8, 1.0)
  EXPECT_NEAR(o.value(1), 0.5, 1e-12);
  EXPECT_NEAR(o.activation(1), 1.0, 1e-12);  // at d_M
  EXPECT_NEAR(o.reference(1), 0.5 * (0.3 - 0.5), 1e-12);
}

TEST_F(Behaviour, ManipulabilityThresholdFromNominalPosture) {
  ManipulabilityParams p;
  auto t = makeManipulability("man", m, p);
  TaskOutput o = run(*t, s);  // s = q0: mu(q0) > mu_m + band (0.4 + 0.12 of mu(q0))
  const double mu0 = o.value(0);
  EXPECT_GT(mu0, 0.0);
  EXPECT_EQ(o.activation(0), 0.0);
  // The same threshold given absolutely: mu = mu_m exactly -> fully active.
  ManipulabilityParams abs;
  abs.min = mu0;
  abs.band = 0.3 * mu0;
  auto t2 = makeManipulability("man", m, abs);
  o = run(*t2, s);
  EXPECT_DOUBLE_EQ(o.activation(0), 1.0);
  EXPECT_NEAR(o.reference(0), 0.5 * 0.3 * mu0, 1e-12);
}

TEST_F(Behaviour, VehicleDistanceLatchesInitialDistanceAndIgnoresAbsentPartner) {
  VehicleDistanceParams p;
  p.partners = 2;
  auto t = makeVehicleDistance("vvd", m, p);
  TaskContext ctx;
  ctx.num_partners = 1;
  ctx.partner_position[0] = s.wTv.translation() + Vector3(4.0, 0.0, 0.0);
  TaskOutput o = run(*t, s, ctx);
  EXPECT_NEAR(o.value(0), 4.0, 1e-12);
  EXPECT_EQ(o.activation(0), 0.0);  // d(0) = 4 > 0.6*4 + 0.3
  EXPECT_EQ(o.activation(1), 0.0);  // absent partner slot
  EXPECT_EQ(o.J.row(1).norm(), 0.0);
  ctx.partner_position[0] = s.wTv.translation() + Vector3(2.4, 0.0, 0.0);  // d = d_m = 0.6 d(0)
  o = run(*t, s, ctx);
  EXPECT_NEAR(o.activation(0), 1.0, 1e-12);
  EXPECT_NEAR(o.reference(0), 0.5 * 0.3, 1e-12);
  t->reset();  // a new run latches again
  o = run(*t, s, ctx);
  EXPECT_EQ(o.activation(0), 0.0);
}

TEST_F(Behaviour, ObjectPoseReferenceSaturationPreservesDirection) {
  auto t = makeObjectPose("obj", m, {});
  ASSERT_TRUE(ok(updateKinematics(m, s, d)));
  TaskContext ctx;
  ctx.wTg = d.arm[0].wTt;
  ctx.wTg.translation() += Vector3(10.0, 5.0, 0.0);
  TaskOutput o = run(*t, s, ctx);
  EXPECT_NEAR(o.error.head<3>().norm(), std::hypot(10.0, 5.0), 1e-9);
  EXPECT_NEAR(o.reference(0), 0.25, 1e-12);
  EXPECT_NEAR(o.reference(1), 0.125, 1e-12);
  EXPECT_NEAR(o.error.tail<3>().norm(), 0.0, 1e-12);
  EXPECT_EQ(o.activation, Vector::Ones(6));
  ctx.wTg.linear() = d.arm[0].wTt.linear() * expSO3(Vector3(0.0, 0.0, 0.2));
  ctx.wTg.translation() = d.arm[0].wTt.translation() + Vector3(0.1, 0.0, 0.0);
  o = run(*t, s, ctx);
  EXPECT_NEAR(o.reference(0), 0.03, 1e-12);  // 0.3 * 0.1, unsaturated
  EXPECT_NEAR(o.reference.tail<3>().norm(), 0.06, 1e-9);
}

TEST_F(Behaviour, RigidGraspDriftCorrection) {
  UvmsData dd(dual);
  UvmsState st(dual);
  st.q(2) += 0.01;  // open the closed chain a little (arm a only)
  ASSERT_TRUE(ok(updateKinematics(dual, st, dd)));
  for (double kc : {0.0, 1.5}) {
    RigidGraspParams p;
    p.drift_gain = kc;
    auto t = makeRigidGrasp("rg", dual, p);
    TaskOutput o = t->makeOutput();
    ASSERT_TRUE(ok(t->update(dual, dd, TaskContext{}, o)));
    const Vector6 cc = closedChainError(dd);  // [p_a - p_b; rho(R_b, R_a)]
    EXPECT_NEAR((o.value - cc).norm(), 0.0, 1e-12);
    EXPECT_GT(o.value.norm(), 1e-3);
    EXPECT_NEAR((o.reference + kc * cc).norm(), 0.0, 1e-12);  // paper (kc = 0): reference 0
    EXPECT_EQ(o.activation, Vector::Ones(6));
    EXPECT_EQ((o.J.block(0, 0, 6, 7) - dd.arm[0].J).norm(), 0.0);
    EXPECT_EQ((o.J.block(0, 7, 6, 7) + dd.arm[1].J).norm(), 0.0);
  }
}

TEST_F(Behaviour, MaskMultipliesActivation) {
  JointLimitsParams p;
  auto t = makeJointLimits("jl", m, p);
  UvmsState st = s;
  st.q(0) = m.arm(0).q_min(0) + 0.05;
  Vector mask = Vector::Ones(7);
  mask(0) = 0.0;
  ASSERT_TRUE(ok(t->setMask(mask)));
  TaskOutput o = run(*t, st);
  EXPECT_EQ(o.activation(0), 0.0);
  EXPECT_EQ(t->setMask(Vector::Ones(3)), Status::SizeMismatch);
  Vector badMask = Vector::Ones(7);
  badMask(2) = 2.0;
  EXPECT_EQ(t->setMask(badMask), Status::InvalidArgument);
}

TEST_F(Behaviour, NonFiniteInputsGiveZeroOutputAndError) {
  auto t = makeObjectPose("obj", m, {});
  ASSERT_TRUE(ok(updateKinematics(m, s, d)));
  TaskContext ctx;
  ctx.wTg.translation() = Vector3(std::nan(""), 0.0, 0.0);
  TaskOutput o = t->makeOutput();
  o.J.setOnes();
  EXPECT_EQ(t->update(m, d, ctx, o), Status::NonFiniteInput);
  EXPECT_EQ(o.J.norm(), 0.0);
  EXPECT_EQ(o.reference.norm(), 0.0);
  TaskOutput wrong;
  wrong.resize(3, m.dof());
  EXPECT_EQ(t->update(m, d, TaskContext{}, wrong), Status::SizeMismatch);
}

TEST_F(Behaviour, InvalidParametersAreRejected) {
  HorizontalAttitudeParams ha;
  ha.max = 0.05;  // band 0.1 > max: inverted thresholds
  EXPECT_THROW(makeHorizontalAttitude("ha", m, ha), std::invalid_argument);
  JointLimitsParams jl;
  jl.band = 5.0;  // wider than half the joint range
  EXPECT_THROW(makeJointLimits("jl", m, jl), std::invalid_argument);
  jl = {};
  jl.arm = 1;  // the single-arm vehicle has one arm
  EXPECT_THROW(makeJointLimits("jl", m, jl), std::invalid_argument);
  CameraCentringParams cc;
  cc.camera = "nope";
  EXPECT_THROW(makeCameraCentring("c", "camera_centring_transport", m, cc), std::invalid_argument);
  EXPECT_THROW(makeRigidGrasp("rg", m, {}), std::invalid_argument);
  RigidGraspParams rg;
  rg.arm_b = 0;
  EXPECT_THROW(makeRigidGrasp("rg", dual, rg), std::invalid_argument);
  VehicleDistanceParams vd;
  vd.partners = 0;
  EXPECT_THROW(makeVehicleDistance("v", m, vd), std::invalid_argument);
}

TEST_F(Behaviour, EveryTaskUpdatesWithoutAllocation) {
  for (const UvmsModel* mm : {&m, &dual}) {
    std::vector<std::unique_ptr<Task>> tasks;
    for (int a = 0; a < mm->numArms(); ++a) {
      JointLimitsParams jl;
      jl.arm = a;
      tasks.push_back(makeJointLimits("jl", *mm, jl));
      for (auto v : {ManipulabilityParams::Variant::Full, ManipulabilityParams::Variant::Position}) {
        ManipulabilityParams mp;
        mp.arm = a;
        mp.variant = v;
        tasks.push_back(makeManipulability("man", *mm, mp));
      }
    }
    tasks.push_back(makeHorizontalAttitude("ha", *mm, {}));
    CameraCentringParams cc;
    cc.camera = "transport";
    tasks.push_back(makeCameraCentring("cct", "camera_centring_transport", *mm, cc));
    cc.camera = "positioning";
    tasks.push_back(makeCameraCentring("ccp", "camera_centring_positioning", *mm, cc));
    CameraHeightDistanceParams hd;
    hd.camera = "positioning";
    tasks.push_back(makeCameraHeightDistance("pcdh", *mm, hd));
    tasks.push_back(makeObjectPose("obj", *mm, {}));
    tasks.push_back(makeVehicleMotionMinimality("vmm", *mm, {}));
    VehicleDistanceParams vd;
    vd.partners = 3;
    tasks.push_back(makeVehicleDistance("vvd", *mm, vd));
    if (mm->numArms() == 2) tasks.push_back(makeRigidGrasp("rg", *mm, {}));
    std::vector<TaskOutput> outs;
    for (auto& t : tasks) outs.push_back(t->makeOutput());
    UvmsData dd(*mm);
    std::mt19937 rng(3);
    std::vector<UvmsState> states;
    for (int k = 0; k < 20; ++k) states.push_back(randomState(*mm, rng));
    TaskContext ctx;
    ctx.num_partners = 2;
    ctx.partner_position[0] = Vector3(3, 4, 5);
    ctx.partner_position[1] = Vector3(-3, 1, 2);
    ctx.wTg = makeTransform(Vector3(1, 2, 3), Vector3(0.1, 0.2, 0.3));
    int okCount = 0;
    {
      AllocationCounter c;
      for (const UvmsState& st : states) {
        if (!ok(updateKinematics(*mm, st, dd))) continue;
        for (std::size_t i = 0; i < tasks.size(); ++i) okCount += ok(tasks[i]->update(*mm, dd, ctx, outs[i]));
      }
      EXPECT_EQ(c.count(), 0u);
    }
    EXPECT_EQ(okCount, static_cast<int>(20 * tasks.size()));
  }
}

}  // namespace
}  // namespace uvms::testing
