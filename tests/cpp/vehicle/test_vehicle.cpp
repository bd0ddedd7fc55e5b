// Vehicle actuation: loading of the shipped vehicle file, thrust curve inversion, allocation (exact when
// feasible, direction-preserving saturation, NaN safety, no allocation), and the body-velocity PI
// controller with damping feed-forward on a simulated single-axis and six-axis plant.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "support/alloc_counter.hpp"
#include "uvms/vehicle/config.hpp"
#include "uvms/vehicle/thrusters.hpp"
#include "uvms/vehicle/velocity_controller.hpp"

using namespace uvms;
using namespace uvms::vehicle;

namespace {

const std::string kVehicleFile = std::string(UVMS_SOURCE_DIR) + "/config/vehicle_single.yaml";

VehicleActuationConfig shipped() {
  return loadVehicleActuation(kVehicleFile);
}

std::string loadError(const std::string& yaml) {
  try {
    loadVehicleActuationString(yaml, "test.yaml");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no error";
}

const char* kMinimal = R"(
dynamics:
  mass: 100
  inertia: [[10, 0, 0], [0, 20, 0], [0, 0, 30]]
  added_mass: [10, 20, 30, 1, 2, 3]
  linear_damping: [10, 20, 30, 1, 2, 3]
  quadratic_damping: [100, 200, 300, 10, 20, 30]
  weight: 981
  buoyancy: 990
  centre_of_gravity: [0, 0, 0.1]
  centre_of_buoyancy: [0, 0, 0]
thrusters:
  - name: t0
    position: [0.5, 0.0, 0.0]
    direction: [1, 0, 0]
    max_thrust_forward: 50
    max_thrust_reverse: 40
    curve: {speed: [-100, 0, 100], thrust: [-40, 0, 50]}
)";

}  // namespace

TEST(VehicleConfig, LoadsTheShippedVehicle) {
  const VehicleActuationConfig c = shipped();
  ASSERT_EQ(c.layout.thrusters.size(), 8u);
  const ThrusterSpec& t = c.layout.thrusters[0];
  EXPECT_EQ(t.name, "h_front_left");
  EXPECT_DOUBLE_EQ(t.max_speed, 380.0);
  EXPECT_DOUBLE_EQ(t.max_forward_thrust, 51.5025);
  EXPECT_DOUBLE_EQ(t.max_reverse_thrust, 40.221);
  EXPECT_NEAR(t.direction.norm(), 1.0, 1e-12);
  // Gains from the critically damped design with the file's masses and damping (surge: M = 170 + 16.365).
  const double M = 170.0 + 16.365, w = kDefaultVelocityBandwidth;
  EXPECT_NEAR(c.controller.kp[0], 2 * M * w - 15.38, 1e-9);
  EXPECT_NEAR(c.controller.ki[0], M * w * w, 1e-9);
  EXPECT_DOUBLE_EQ(c.controller.linear_damping[2], 55.35);
  EXPECT_DOUBLE_EQ(c.controller.quadratic_damping[5], 81.08);
  const AllocationModel m(c.layout);
  EXPECT_EQ(m.rank(), 6);
}

TEST(VehicleConfig, ErrorsNameFileKeyAndProblem) {
  EXPECT_EQ(loadError(kMinimal), "no error");
  std::string y = kMinimal;
  EXPECT_EQ(loadError(y.replace(y.find("mass: 100"), 9, "mass: -1")),
            "test.yaml: dynamics.mass: must be > 0 (got -1)");
  y = kMinimal;
  EXPECT_EQ(loadError(y.replace(y.find("[-40, 0, 50]"), 12, "[-40, 1, 50]")),
            "test.yaml: thrusters[0].curve.thrust: thrust at speed 0 must be 0");
  y = kMinimal;
  EXPECT_EQ(loadError(y.replace(y.find("[-100, 0, 100]"), 14, "[-100, 0, -1]")),
            "test.yaml: thrusters[0].curve.speed: must be strictly increasing");
  y = kMinimal;
  EXPECT_EQ(loadError(y.replace(y.find("max_thrust_forward: 50"), 22, "max_thrust_forward: 60")),
            "test.yaml: thrusters[0].curve.thrust: does not reach max_thrust_forward");
  y = kMinimal;
  EXPECT_EQ(loadError(y.replace(y.find("    direction: [1, 0, 0]"), 24, "    direction: [0, 0, 0]")),
            "test.yaml: thrusters[0].direction: must be non-zero");
  y = kMinimal;
  EXPECT_EQ(loadError(y.replace(y.find("    direction"), 4, "    colour: red\n    ")),
            "test.yaml: thrusters[0].colour: unknown key");
  y = kMinimal;
  EXPECT_EQ(loadError(y + "velocity_controller: {kp: [1, 2, 3]}\n"),
            "test.yaml: velocity_controller.kp: expected 6 numbers, got 3");
  EXPECT_EQ(loadError(y + "velocity_controller: {ki: [1, 2, 3, 4, 5, -6]}\n"),
            "test.yaml: velocity_controller.ki[5]: must be >= 0 and finite, got -6.000000");
  EXPECT_EQ(loadError(y + "velocity_controller: {bandwidth: 0}\n"),
            "test.yaml: velocity_controller.bandwidth: must be > 0 rad/s");
  // Both sections are required here (the model alone does without them).
  EXPECT_EQ(loadError(y.substr(0, y.find("thrusters:"))),
            "test.yaml: thrusters: missing required section (the thruster layout of the vehicle controller)");
  EXPECT_EQ(loadError(y.substr(y.find("thrusters:"))),
            "test.yaml: dynamics: missing required section (masses and damping of the controller)");
  EXPECT_EQ(loadError("dynamics: {}\n"), "test.yaml: dynamics.mass: missing required key (a number)");
  // Duplicate keys, absurd and non-finite numbers, an empty layout (one reader for every file).
  EXPECT_EQ(loadError(y + "thrusters: []\n").rfind("test.yaml: thrusters: duplicate key", 0), 0u)
      << loadError(y + "thrusters: []\n");
  EXPECT_EQ(loadError(y.substr(0, y.find("thrusters:")) + "thrusters: []\n"),
            "test.yaml: thrusters: must not be empty (omit the section for a vehicle without thrusters)");
  EXPECT_EQ(loadError(std::string(y).replace(y.find("mass: 100"), 9, "mass: 1e300")),
            "test.yaml: dynamics.mass: absurd value 1e+300 (every number must be within +-1e+09)");
  EXPECT_EQ(loadError(std::string(y).replace(y.find("mass: 100"), 9, "mass: .inf")),
            "test.yaml: dynamics.mass: must be finite (got inf)");
  EXPECT_EQ(loadError(std::string(y).replace(y.find("[0.5, 0.0, 0.0]"), 15, "[500, 0.0, 0.0]")),
            "test.yaml: thrusters[0].position[0]: must be in [-100, 100] (got 500)");
  EXPECT_NE(loadError("thrusters: [\n").find("test.yaml: YAML syntax error"), std::string::npos);
  try {
    loadVehicleActuation("/nonexistent/vehicle.yaml");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/vehicle.yaml"), std::string::npos);
  }
  // Explicit gains override the design.
  const auto c = loadVehicleActuationString(
      y + "velocity_controller: {kp: [1, 2, 3, 4, 5, 6], ki: [0, 0, 0, 0, 0, 0], bandwidth: 1}\n", "t");
  EXPECT_DOUBLE_EQ(c.controller.kp[3], 4.0);
  EXPECT_DOUBLE_EQ(c.controller.ki[0], 0.0);
}

TEST(ThrustCurve, InverseOfTheTableAndClamped) {
  const ThrusterSpec t = shipped().layout.thrusters[0];
  for (double n = -380.0; n <= 380.0; n += 3.7) {
    const double f = speedToThrust(t, n);
    EXPECT_NEAR(thrustToSpeed(t, f), n, 1e-9) << n;
  }
  EXPECT_DOUBLE_EQ(thrustToSpeed(t, 12.875625), 190.0);
  EXPECT_DOUBLE_EQ(thrustToSpeed(t, -10.05525), -190.0);
  EXPECT_DOUBLE_EQ(thrustToSpeed(t, 1e6), 380.0);
  EXPECT_DOUBLE_EQ(thrustToSpeed(t, -1e6), -380.0);
  EXPECT_DOUBLE_EQ(thrustToSpeed(t, 0.0), 0.0);
  EXPECT_DOUBLE_EQ(thrustToSpeed(t, std::numeric_limits<double>::quiet_NaN()), 0.0);
  EXPECT_DOUBLE_EQ(speedToThrust(t, std::numeric_limits<double>::infinity()), 0.0);
  // A flat (dead-band) segment maps to the speed closest to zero.
  ThrusterSpec d = t;
  d.curve_speed = {-10, -2, 0, 2, 10};
  d.curve_thrust = {-5, 0, 0, 0, 5};
  EXPECT_DOUBLE_EQ(thrustToSpeed(d, 2.5), 6.0);
  EXPECT_DOUBLE_EQ(thrustToSpeed(d, -2.5), -6.0);
  EXPECT_DOUBLE_EQ(thrustToSpeed(d, 1e-12), 2.0 + 8.0 * 1e-12 / 5.0);
}

TEST(Allocation, ReproducesTheWrenchWhenFeasible) {
  const AllocationModel m(shipped().layout);
  AllocationData d(m);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int exact = 0;
  for (int k = 0; k < 200; ++k) {
    Vector6 tau;
    for (int i = 0; i < 6; ++i) tau[i] = (i < 3 ? 40.0 : 10.0) * u(rng);
    ASSERT_EQ(allocate(m, tau, d), Status::Ok);
    if (d.saturated) continue;
    ++exact;
    EXPECT_LT((d.achieved - tau).norm(), 1e-9 * (1.0 + tau.norm()));
    EXPECT_LT((m.configuration() * d.thrust - tau).norm(), 1e-9 * (1.0 + tau.norm()));
    for (int i = 0; i < m.size(); ++i) {
      const ThrusterSpec& t = m.layout().thrusters[static_cast<std::size_t>(i)];
      EXPECT_NEAR(speedToThrust(t, d.speed[i]), d.thrust[i], 1e-9);
    }
  }
  EXPECT_GT(exact, 100);  // most of these are feasible
  // Minimum-norm: the pseudo-inverse solution has no component in the null space of T.
  Vector6 tau;
  tau << 30, -20, 10, 2, -3, 4;
  allocate(m, tau, d);
  Eigen::JacobiSVD<Matrix> svd(m.configuration(), Eigen::ComputeFullV);
  const Matrix null = svd.matrixV().rightCols(m.size() - 6);
  EXPECT_LT((null.transpose() * d.thrust).norm(), 1e-9);
}

TEST(Allocation, SaturationKeepsTheWrenchDirection) {
  const AllocationModel m(shipped().layout);
  AllocationData d(m);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 200; ++k) {
    Vector6 tau;
    for (int i = 0; i < 6; ++i) tau[i] = (i < 3 ? 2000.0 : 500.0) * u(rng);
    ASSERT_EQ(allocate(m, tau, d), Status::Ok);
    ASSERT_TRUE(d.saturated);
    EXPECT_GT(d.scale, 0.0);
    EXPECT_LT(d.scale, 1.0);
    // Same direction, scaled magnitude.
    EXPECT_LT((d.achieved - d.scale * tau).norm(), 1e-9 * tau.norm());
    EXPECT_NEAR(d.achieved.normalized().dot(tau.normalized()), 1.0, 1e-12);
    // Every thruster within its direction-dependent limit, at least one on it.
    double worst = 0.0;
    for (int i = 0; i < m.size(); ++i) {
      const ThrusterSpec& t = m.layout().thrusters[static_cast<std::size_t>(i)];
      const double lim = d.thrust[i] >= 0 ? t.max_forward_thrust : t.max_reverse_thrust;
      EXPECT_LE(std::fabs(d.thrust[i]), lim * (1 + 1e-12));
      EXPECT_LE(std::fabs(d.speed[i]), t.max_speed);
      worst = std::max(worst, std::fabs(d.thrust[i]) / lim);
    }
    EXPECT_NEAR(worst, 1.0, 1e-12);
  }
  // Pure surge beyond capacity: 4 horizontal thrusters at 45 deg, reverse limit binds on none, forward on
  // all.
  Vector6 surge = Vector6::Zero();
  surge[0] = 1000;
  allocate(m, surge, d);
  EXPECT_NEAR(d.achieved[0], 4 * 51.5025 * std::sqrt(0.5), 1e-6);
  EXPECT_LT(d.achieved.tail<5>().norm(), 1e-9);
  // Reverse surge is limited by the (smaller) reverse thrust.
  surge[0] = -1000;
  allocate(m, surge, d);
  EXPECT_NEAR(d.achieved[0], -4 * 40.221 * std::sqrt(0.5), 1e-6);
}

TEST(Allocation, NonFiniteWrenchGivesZeroAndNoAllocation) {
  const AllocationModel m(shipped().layout);
  AllocationData d(m);
  Vector6 tau = Vector6::Constant(10.0);
  {
    uvms::testing::AllocationCounter c;
    EXPECT_EQ(allocate(m, tau, d), Status::Ok);
    tau[4] = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(allocate(m, tau, d), Status::NonFiniteInput);
    EXPECT_EQ(c.count(), 0u);
  }
  EXPECT_TRUE(d.thrust.isZero(0.0));
  EXPECT_TRUE(d.speed.isZero(0.0));
  EXPECT_FALSE(d.saturated);
  AllocationData wrong(m);
  wrong.thrust.resize(3);
  EXPECT_EQ(allocate(m, Vector6::Zero(), wrong), Status::SizeMismatch);
}

namespace {
// One axis of the vehicle: M dv/dt = -(Dl + Dq |v|) v + tau + disturbance.
struct Axis {
  double M, Dl, Dq, v = 0.0;
  void step(double tau, double dist, double dt) {
    const int n = 10;
    for (int k = 0; k < n; ++k) v += dt / n * (tau + dist - (Dl + Dq * std::fabs(v)) * v) / M;
  }
};
}  // namespace

TEST(VelocityController, FeedForwardTracksAndIntegralRemovesDisturbance) {
  const VehicleActuationConfig c = shipped();
  VelocityController ctl(c.controller);
  const double M = 170.0 + 16.365;
  Axis surge{M, c.controller.linear_damping[0], c.controller.quadratic_damping[0]};
  const double dt = 0.01, ref = 0.3, dist = -20.0;  // 20 N of current drag
  Vector6 nu_ref = Vector6::Zero(), nu = Vector6::Zero(), tau;
  nu_ref[0] = ref;
  double t = 0.0, t90 = -1.0, peak = 0.0;
  for (int k = 0; k < 3000; ++k) {
    nu[0] = surge.v;
    {
      uvms::testing::AllocationCounter a;
      ASSERT_EQ(ctl.update(t, nu_ref, nu, false, tau), Status::Ok);
      ASSERT_EQ(a.count(), 0u);
    }
    surge.step(tau[0], dist, dt);
    t += dt;
    if (t90 < 0 && surge.v >= 0.9 * ref) t90 = t;
    peak = std::max(peak, surge.v);
  }
  EXPECT_NEAR(surge.v, ref, 1e-4) << "the integral removes the constant disturbance";
  EXPECT_NEAR(ctl.integralTerm()[0], -dist, 0.1);
  EXPECT_GT(t90, 0.0);
  EXPECT_LT(t90, 2.5) << "closed-loop bandwidth ~ 2 rad/s";
  EXPECT_LT(peak, ref * 1.15) << "critically damped design: small overshoot only";
  // Steady state: the feed-forward supplies the damping, the integral the disturbance.
  const double ff = (c.controller.linear_damping[0] + c.controller.quadratic_damping[0] * ref) * ref;
  EXPECT_NEAR(tau[0], ff - dist, 0.5);
  // Other axes at rest: zero wrench.
  EXPECT_LT(tau.tail<5>().norm(), 1e-9);
}

TEST(VelocityController, WithoutDisturbanceFeedForwardAloneIsExact) {
  VelocityControllerConfig cfg;
  cfg.linear_damping = Vector6::Constant(10.0);
  cfg.quadratic_damping = Vector6::Constant(50.0);
  VelocityController ctl(cfg);  // Kp = Ki = 0: pure feed-forward
  Axis yaw{30.0, 10.0, 50.0};
  Vector6 nu_ref = Vector6::Zero(), nu = Vector6::Zero(), tau;
  nu_ref[5] = -0.2;
  for (int k = 0; k < 2000; ++k) {
    nu[5] = yaw.v;
    ctl.update(0.01 * k, nu_ref, nu, false, tau);
    yaw.step(tau[5], 0.0, 0.01);
  }
  EXPECT_NEAR(yaw.v, -0.2, 1e-6);
}

TEST(VelocityController, AntiWindupNonFiniteAndGaps) {
  VelocityControllerConfig cfg;
  cfg.kp = Vector6::Constant(100.0);
  cfg.ki = Vector6::Constant(50.0);
  cfg.integral_limit = Vector6::Constant(30.0);
  VelocityController ctl(cfg);
  Vector6 ref = Vector6::Constant(1.0), nu = Vector6::Zero(), tau;
  ctl.update(0.0, ref, nu, false, tau);
  ctl.update(0.1, ref, nu, false, tau);
  EXPECT_NEAR(ctl.integralTerm()[0], 50.0 * 1.0 * 0.1, 1e-12);
  // Saturated: the integral does not grow in the direction of the error...
  ctl.update(0.2, ref, nu, true, tau);
  EXPECT_NEAR(ctl.integralTerm()[0], 5.0, 1e-12);
  // ...but may shrink.
  ctl.update(0.3, -ref, nu, true, tau);
  EXPECT_NEAR(ctl.integralTerm()[0], 0.0, 1e-12);
  // Clamped to integral_limit.
  for (int k = 0; k < 100; ++k) ctl.update(0.4 + 0.1 * k, ref, nu, false, tau);
  EXPECT_DOUBLE_EQ(ctl.integralTerm()[0], 30.0);
  // A gap larger than max_dt does not integrate.
  ctl.reset();
  ctl.update(100.0, ref, nu, false, tau);
  ctl.update(101.0, ref, nu, false, tau);
  EXPECT_DOUBLE_EQ(ctl.integralTerm()[0], 0.0);
  // NaN in: zero out, integral kept.
  ctl.update(101.1, ref, nu, false, tau);
  const double before = ctl.integralTerm()[0];
  nu[2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(ctl.update(101.2, ref, nu, false, tau), Status::NonFiniteInput);
  EXPECT_TRUE(tau.isZero(0.0));
  EXPECT_DOUBLE_EQ(ctl.integralTerm()[0], before);
  cfg.kp[3] = -1;
  try {
    VelocityController bad(cfg);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("velocity_controller.kp[3]"), std::string::npos);
  }
}

TEST(VelocityController, ClosedLoopWithAllocationOnAllSixAxes) {
  // Vehicle with diagonal dynamics driven through the real allocation: a combined reference is reached.
  const VehicleActuationConfig c = shipped();
  const AllocationModel m(c.layout);
  AllocationData d(m);
  VelocityController ctl(c.controller);
  const double mass = 170.0;
  const double Md[6] = {mass + 16.365,    mass + 163.647,   mass + 163.647,
                        25.7079 + 24.547, 59.0505 + 28.202, 39.3476 + 27.711};
  Axis ax[6] = {};
  for (int i = 0; i < 6; ++i)
    ax[i] = Axis{Md[i], c.controller.linear_damping[i], c.controller.quadratic_damping[i]};
  Vector6 ref;
  ref << 0.2, -0.1, 0.05, 0.0, 0.0, 0.1;
  Vector6 nu = Vector6::Zero(), tau;
  for (int k = 0; k < 2000; ++k) {
    for (int i = 0; i < 6; ++i) nu[i] = ax[i].v;
    ctl.update(0.01 * k, ref, nu, d.saturated, tau);
    ASSERT_EQ(allocate(m, tau, d), Status::Ok);
    for (int i = 0; i < 6; ++i) ax[i].step(d.achieved[i], 0.0, 0.01);
  }
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(ax[i].v, ref[i], 1e-4) << "axis " << i;
}
