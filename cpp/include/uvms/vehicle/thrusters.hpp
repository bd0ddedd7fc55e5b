// Thruster layout, allocation and thrust-to-speed curve (body frame <v>, NED body axes: x forward,
// y starboard, z down; wrench = [force; torque about the origin of <v>]).
//
// Allocation: thrust f (n) from a wanted wrench tau (6): f = T^+ tau with T (6 x n), column i =
// [d_i; r_i x d_i] (d_i unit thrust direction, r_i position). T^+ is the Moore-Penrose pseudo-inverse
// computed once at configuration (SVD, singular values below 1e-9 * max treated as zero), restricted to
// the controllable directions. Saturation preserves the wrench direction: if some f_i exceeds its limit
// (max_forward_thrust for f_i > 0, max_reverse_thrust for f_i < 0) the whole f is scaled by the largest
// s in (0, 1] that satisfies every limit, so T f = s T T^+ tau (same direction, smaller magnitude).
//
// Thrust-to-speed: the configured curve thrust(speed) is piecewise linear over a table (speed strictly
// increasing, thrust non-decreasing, through (0, 0)), as in the vehicle file; it is inverted exactly on
// each segment (flat segments map to the speed closest to zero) and clamped to the table's ends.
#pragma once
#include <string>
#include <vector>

#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"

namespace uvms::vehicle {

struct ThrusterSpec {
  std::string name;
  int node_id = 0;  // CANopen node of the drive; not in the vehicle file (0): uvmsd's can.thrusters.node_ids
  Vector3 position = Vector3::Zero();    // m, in <v>
  Vector3 direction = Vector3::UnitX();  // thrust direction for positive speed, in <v> (normalised on load)
  double max_forward_thrust = 0.0;       // N, > 0 (allocation limit for f > 0)
  double max_reverse_thrust = 0.0;       // N, > 0 (magnitude; allocation limit for f < 0)
  double time_constant = 0.0;            // s, first-order speed response (simulation / documentation)
  std::vector<double> curve_speed;       // rad/s, strictly increasing, contains 0
  std::vector<double> curve_thrust;      // N, non-decreasing, 0 at speed 0, reaches both max thrusts
  double max_speed = 0.0;                // rad/s: max |curve_speed| (set by validate/finalise)
};

struct ThrusterLayout {
  std::vector<ThrusterSpec> thrusters;
  // Throws std::invalid_argument "<context>[i].<key>: <problem>" (also duplicate names / node ids).
  void validate(const std::string& context = "thrusters") const;
  // Normalises directions and sets max_speed from the curves, then validates.
  void finalise(const std::string& context = "thrusters");
};

// Thrust (N) -> speed (rad/s) and back, per the curve above. Non-finite input -> 0.
double thrustToSpeed(const ThrusterSpec& s, double thrust) noexcept;
double speedToThrust(const ThrusterSpec& s, double speed) noexcept;

// Immutable allocation model built at configuration.
class AllocationModel {
 public:
  explicit AllocationModel(ThrusterLayout layout);  // validates (throws)
  int size() const noexcept { return static_cast<int>(layout_.thrusters.size()); }
  const ThrusterLayout& layout() const noexcept { return layout_; }
  const Matrix& configuration() const noexcept { return T_; }      // T, 6 x n
  const Matrix& pseudoInverse() const noexcept { return Tpinv_; }  // T^+, n x 6
  int rank() const noexcept { return rank_; }

 private:
  ThrusterLayout layout_;
  Matrix T_, Tpinv_;
  int rank_ = 0;
};

struct AllocationData {
  explicit AllocationData(const AllocationModel& m);
  Vector thrust;                       // n, N (after saturation)
  Vector speed;                        // n, rad/s (thrust-to-speed of `thrust`, clamped to max_speed)
  Vector6 achieved = Vector6::Zero();  // T * thrust
  double scale = 1.0;                  // saturation factor s in (0, 1]; 1 = not saturated
  bool saturated = false;
};

// tau -> thrust and speed. NaN/Inf in tau -> zero thrust and speed, NonFiniteInput. No allocation.
Status allocate(const AllocationModel& m, const Vector6& tau, AllocationData& d) noexcept;

}  // namespace uvms::vehicle
