// URDF -> KDL chain: limits, fixed-joint folding, forward kinematics against an independent DH
// evaluation and KDL's own solver, and the error messages.
#include <gtest/gtest.h>

#include <cmath>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <random>
#include <stdexcept>
#include <string>

#include "uvms/model/lie.hpp"
#include "uvms/model/urdf_chain.hpp"
#include "uvms/model/uvms_model.hpp"

namespace {
using namespace uvms;
const std::string kArm = std::string(UVMS_SOURCE_DIR) + "/config/arm7.urdf";

// Standard DH of algorithm.md section 9 (what config/arm7.urdf claims to implement).
Isometry dhFk(const Vector& q) {
  const double d[7] = {0.34, 0, 0.4, 0, 0.4, 0, 0.126};
  const double pi = 3.14159265358979323846;
  const double al[7] = {-pi / 2, pi / 2, pi / 2, -pi / 2, -pi / 2, pi / 2, 0};
  Isometry T = Isometry::Identity();
  for (int i = 0; i < 7; ++i) {
    T = T * Eigen::AngleAxisd(q[i], Vector3::UnitZ()) * Eigen::Translation3d(0, 0, d[i]) *
        Eigen::AngleAxisd(al[i], Vector3::UnitX());
  }
  return T;
}

std::string messageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<no exception>";
}

// Two revolute joints with fixed joints before, between and after them.
std::string smallUrdf(
    const std::string& j2type = "revolute",
    const std::string& limit2 = "<limit lower=\"-1\" upper=\"1\" velocity=\"0.5\" effort=\"1\"/>") {
  return R"(<?xml version="1.0"?>
<robot name="t">
  <link name="world"/><link name="base"/><link name="l1"/><link name="mid"/><link name="l2"/><link name="tool"/>
  <link name="other"/>
  <joint name="f0" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0.1 0 0" rpy="0 0 0.3"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2" rpy="0.1 0 0"/>
    <axis xyz="0 0 2"/><limit lower="-2" upper="2.5" velocity="1.5" effort="1"/></joint>
  <joint name="fm" type="fixed"><parent link="l1"/><child link="mid"/><origin xyz="0.3 0 0" rpy="0 0.2 0"/></joint>
  <joint name="j2" type=")" +
         j2type + R"("><parent link="mid"/><child link="l2"/><origin xyz="0 0.1 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>)" +
         limit2 + R"(</joint>
  <joint name="ft" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0 0.15" rpy="0.5 0 0"/></joint>
  <joint name="fo" type="fixed"><parent link="world"/><child link="other"/><origin xyz="1 0 0" rpy="0 0 0"/></joint>
</robot>)";
}

Isometry smallFk(double q1, double q2) {  // by hand from the URDF above, base -> tool
  auto tf = [](Vector3 p, Vector3 rpy) { return makeTransform(p, rpy); };
  return tf({0, 0, 0.2}, {0.1, 0, 0}) * Eigen::AngleAxisd(q1, Vector3::UnitZ()) *
         tf({0.3, 0, 0}, {0, 0.2, 0}) * tf({0, 0.1, 0}, {0, 0, 0}) * Eigen::AngleAxisd(q2, Vector3::UnitY()) *
         tf({0, 0, 0.15}, {0.5, 0, 0});
}

Isometry modelFk(const UvmsModel& m, const Vector& q) {
  UvmsData d(m);
  d.state.q = q;
  d.state.wTv = Isometry::Identity();
  EXPECT_EQ(updateKinematics(m, d), Status::Ok);
  return d.arm[0].bTe;
}

UvmsModel modelOf(const ArmChain& c) {
  ArmModel a;
  a.name = "a";
  a.chain = c.chain;
  a.joint_names = c.joint_names;
  a.q_min = c.q_min;
  a.q_max = c.q_max;
  a.qdot_max = c.qdot_max;
  return UvmsModel("t", {a}, {});
}

TEST(Urdf, ShippedArmLimitsAndNames) {
  const ArmChain c = loadUrdfChain(kArm, "arm_base", "arm_flange");
  ASSERT_EQ(c.joints(), 7);
  EXPECT_EQ(c.chain.getNrOfJoints(), 7u);
  EXPECT_EQ(c.joint_names.front(), "arm_joint1");
  EXPECT_EQ(c.joint_names.back(), "arm_joint7");
  const double lim[7] = {2.96, 2.09, 2.96, 2.09, 2.96, 2.09, 3.05};
  for (int i = 0; i < 7; ++i) {
    EXPECT_DOUBLE_EQ(c.q_max[i], lim[i]);
    EXPECT_DOUBLE_EQ(c.q_min[i], -lim[i]);
    EXPECT_GT(c.qdot_max[i], 0.5);
    EXPECT_LT(c.qdot_max[i], 2.0);
  }
}

TEST(Urdf, ShippedArmMatchesDhAndKdl) {
  const ArmChain c = loadUrdfChain(kArm, "arm_base", "arm_flange");
  const UvmsModel m = modelOf(c);
  KDL::ChainFkSolverPos_recursive kdl(c.chain);
  std::mt19937 g(11);
  for (int k = 0; k < 200; ++k) {
    Vector q(7);
    for (int i = 0; i < 7; ++i) q[i] = std::uniform_real_distribution<double>(c.q_min[i], c.q_max[i])(g);
    const Isometry ref = dhFk(q);
    const Isometry T = modelFk(m, q);
    EXPECT_LE((T.matrix() - ref.matrix()).norm(), 1e-12);
    KDL::JntArray jq(7);
    for (int i = 0; i < 7; ++i) jq(static_cast<unsigned>(i)) = q[i];
    KDL::Frame f;
    ASSERT_GE(kdl.JntToCart(jq, f), 0);
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(f.p[r], ref.translation()[r], 1e-12);
      for (int cc = 0; cc < 3; ++cc) EXPECT_NEAR(f.M(r, cc), ref.linear()(r, cc), 1e-12);
    }
  }
  // reach: fully stretched, base to flange
  EXPECT_NEAR(dhFk(Vector::Zero(7)).translation().norm(), 1.266, 1e-12);
}

TEST(Urdf, FixedJointsAreFoldedAndAxesNormalised) {
  const ArmChain c = parseUrdfChain(smallUrdf(), "base", "tool", "small.urdf");
  ASSERT_EQ(c.joints(), 2);
  EXPECT_EQ(c.chain.getNrOfSegments(), 2u);
  EXPECT_EQ(c.joint_names[0], "j1");
  EXPECT_EQ(c.joint_names[1], "j2");
  EXPECT_DOUBLE_EQ(c.q_min[0], -2.0);
  EXPECT_DOUBLE_EQ(c.q_max[0], 2.5);
  EXPECT_DOUBLE_EQ(c.qdot_max[0], 1.5);
  EXPECT_DOUBLE_EQ(c.qdot_max[1], 0.5);
  const UvmsModel m = modelOf(c);
  for (double q1 : {-1.0, 0.0, 0.7})
    for (double q2 : {-0.5, 0.0, 0.9}) {
      Vector q(2);
      q << q1, q2;
      EXPECT_LE((modelFk(m, q).matrix() - smallFk(q1, q2).matrix()).norm(), 1e-12);
    }
  // A chain that starts above leading fixed joints includes them.
  const ArmChain w = parseUrdfChain(smallUrdf(), "world", "l2", "small.urdf");
  ASSERT_EQ(w.joints(), 2);
  Vector q(2);
  q << 0.4, -0.3;
  const Isometry expect = makeTransform({0.1, 0, 0}, {0, 0, 0.3}) * smallFk(0.4, -0.3) *
                          makeTransform({0, 0, 0.15}, {0.5, 0, 0}).inverse();
  EXPECT_LE((modelFk(modelOf(w), q).matrix() - expect.matrix()).norm(), 1e-12);
}

TEST(Urdf, ErrorsNameFileLinkJointAndProblem) {
  std::string m = messageOf([] { parseUrdfChain(smallUrdf(), "base", "nosuch", "small.urdf"); });
  EXPECT_NE(m.find("small.urdf"), std::string::npos) << m;
  EXPECT_NE(m.find("'nosuch'"), std::string::npos) << m;
  EXPECT_NE(m.find("does not exist"), std::string::npos) << m;

  m = messageOf([] { parseUrdfChain(smallUrdf(), "nobase", "tool", "small.urdf"); });
  EXPECT_NE(m.find("'nobase'"), std::string::npos) << m;

  for (const std::string type : {"prismatic", "continuous", "floating", "planar"}) {
    m = messageOf([&] { parseUrdfChain(smallUrdf(type), "base", "tool", "small.urdf"); });
    EXPECT_NE(m.find("small.urdf"), std::string::npos) << m;
    EXPECT_NE(m.find("joint 'j2'"), std::string::npos) << m;
    EXPECT_NE(m.find("unsupported type '" + type + "'"), std::string::npos) << m;
  }

  m = messageOf([] { parseUrdfChain(smallUrdf(), "l2", "base", "small.urdf"); });
  EXPECT_NE(m.find("broken chain"), std::string::npos) << m;
  EXPECT_NE(m.find("'base'"), std::string::npos) << m;
  m = messageOf([] { parseUrdfChain(smallUrdf(), "base", "other", "small.urdf"); });
  EXPECT_NE(m.find("is not below link 'base'"), std::string::npos) << m;

  m = messageOf([] {
    parseUrdfChain(smallUrdf("revolute", "<limit lower=\"1\" upper=\"-1\" velocity=\"1\" effort=\"1\"/>"),
                   "base", "tool", "small.urdf");
  });
  EXPECT_NE(m.find("joint 'j2'"), std::string::npos) << m;
  EXPECT_NE(m.find("must be < upper"), std::string::npos) << m;

  m = messageOf([] {
    parseUrdfChain(smallUrdf("revolute", "<limit lower=\"-1\" upper=\"1\" velocity=\"0\" effort=\"1\"/>"),
                   "base", "tool", "small.urdf");
  });
  EXPECT_NE(m.find("velocity"), std::string::npos) << m;

  m = messageOf([] { parseUrdfChain(smallUrdf(), "l1", "mid", "small.urdf"); });
  EXPECT_NE(m.find("no revolute joint"), std::string::npos) << m;

  m = messageOf([] { parseUrdfChain("<robot name=\"x\"><link name=", "a", "b", "bad.urdf"); });
  EXPECT_NE(m.find("bad.urdf"), std::string::npos) << m;
  EXPECT_NE(m.find("parse error"), std::string::npos) << m;

  m = messageOf([] { loadUrdfChain("/nonexistent/arm.urdf", "a", "b"); });
  EXPECT_NE(m.find("/nonexistent/arm.urdf"), std::string::npos) << m;
  EXPECT_NE(m.find("cannot open"), std::string::npos) << m;
}

}  // namespace
