// Unit conversion between the control layer (rad, rad/s) and a set of CiA 402 CSV drives of a Master:
// the arm driver (one drive per joint: position feedback + velocity command) and the thruster driver
// (one drive per thruster: propeller speed command + speed feedback) are both an AxisGroup.
//
//   position[rad]     = (counts - offset_counts) / counts_per_rad
//   command[vel unit] = round(velocity[rad/s] * velocity_counts_per_rad_s), clamped to max_velocity
//
// All methods after construction are noexcept and allocation-free (Eigen::Ref on preallocated vectors).
#pragma once
#include <limits>
#include <string>
#include <vector>

#include "uvms/canopen/master.hpp"
#include "uvms/core/types.hpp"

namespace uvms::canopen {

struct AxisConversion {
  std::string name;                        // joint / thruster name, for messages
  double counts_per_rad = 0.0;             // position scale (sign gives the direction), != 0
  double offset_counts = 0.0;              // counts at 0 rad
  double velocity_counts_per_rad_s = 0.0;  // velocity scale of 0x60FF / 0x606C, != 0
  double max_velocity = std::numeric_limits<double>::infinity();   // rad/s, > 0; commands are clamped
  double min_position = -std::numeric_limits<double>::infinity();  // rad; feedback outside -> invalid
  double max_position = std::numeric_limits<double>::infinity();
  // Throws std::invalid_argument "<context>.<key>: <problem>".
  void validate(const std::string& context) const;
};

class AxisGroup {
 public:
  // drives[k] is the Master drive index of axis k. Throws std::invalid_argument on size mismatch,
  // unknown drive index or invalid conversion.
  AxisGroup(Master& master, std::vector<std::size_t> drives, std::vector<AxisConversion> axes);

  std::size_t size() const noexcept { return axes_.size(); }
  const AxisConversion& axis(std::size_t k) const noexcept { return axes_[k]; }
  std::size_t driveIndex(std::size_t k) const noexcept { return drives_[k]; }

  // Feedback in rad. Per-axis flags in `valid`: a value is valid when the drive has sent feedback, it is
  // not the INTEGER32 invalid marker -2^31, and it is within [min_position, max_position] (+ margin). Returns
  // Ok when all are valid, otherwise InvalidArgument (out of range / no feedback) and the invalid entries are
  // left at their last valid value (0 before any). SizeMismatch when q has the wrong size.
  Status readPositions(VectorRef q) noexcept;
  Status readVelocities(VectorRef qdot) const noexcept;  // rad/s from 0x606C
  bool positionValid(std::size_t k) const noexcept { return valid_[k] != 0; }

  // Command velocities (rad/s) and enable state to the master. Non-finite entries -> all commands zero
  // and NonFiniteInput; |v| > max_velocity is clamped (Ok is still returned; clampedCount() counts it).
  Status writeVelocities(ConstVectorRef qdot, bool enable) noexcept;
  // All commands zero (drives stay enabled, so they hold still).
  void writeZero(bool enable) noexcept;

  // Every drive of the group is operational / none is faulted (see DriveStatus).
  bool allOperational() const noexcept;
  bool anyFaulted() const noexcept;
  // First faulted axis, or size() when none.
  std::size_t firstFaulted() const noexcept;
  std::uint64_t clampedCount() const noexcept { return clamped_; }

  double positionMargin = 0.05;  // rad of tolerance on [min_position, max_position]

 private:
  Master& master_;
  std::vector<std::size_t> drives_;
  std::vector<AxisConversion> axes_;
  Vector last_q_;
  std::vector<unsigned char> valid_;
  std::uint64_t clamped_ = 0;
};

// The arm driver and the thruster driver are both axis groups (names document intent at call sites).
using ArmDriver = AxisGroup;
using ThrusterDriver = AxisGroup;

}  // namespace uvms::canopen
