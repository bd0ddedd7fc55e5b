// Guarded decoding of the LCM messages uvmsd receives (private to lcm_io.cpp). The generated decoders
// are not safe on hostile bytes: a negative or huge array count makes std::vector::resize throw
// std::length_error / std::bad_alloc, and an exception must never leave an LCM handler (it would end
// uvmsd). Every decoder call goes through decodeGuarded(): decoding inside try/catch, the whole buffer
// consumed, then every double of the message finite (a sender that puts NaN or Inf into any field is
// broken, whether or not the daemon reads that field). On failure it returns false with the reason,
// which the caller counts and reports as a rejected message.
#pragma once
#include <climits>
#include <cmath>
#include <cstddef>
#include <exception>
#include <string>
#include <uvms_msgs/lockstep_t.hpp>
#include <uvms_msgs/navigation_t.hpp>
#include <uvms_msgs/supervisor_command_t.hpp>
#include <uvms_msgs/vehicle_state_t.hpp>
#include <vector>

namespace uvms::daemon::detail {

inline bool finite(const double* v, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}
inline bool finite(const std::vector<double>& v) noexcept {
  return finite(v.data(), v.size());
}
inline bool finite(const uvms_msgs::pose_t& p) noexcept {
  return finite(p.position, 3) && finite(p.orientation, 4);
}

// Every double field of each received type.
inline bool finiteFields(const uvms_msgs::navigation_t& m) noexcept {
  return finite(m.pose) && finite(m.velocity, 6);
}
inline bool finiteFields(const uvms_msgs::supervisor_command_t& m) noexcept {
  return finite(m.goal);
}
inline bool finiteFields(const uvms_msgs::lockstep_t& m) noexcept {
  return std::isfinite(m.t);
}
inline bool finiteFields(const uvms_msgs::vehicle_state_t& m) noexcept {
  if (!std::isfinite(m.t) || !finite(m.q) || !finite(m.qdot) || !finite(m.vehicle_pose) ||
      !finite(m.vehicle_velocity, 6) || !finite(m.tool_pose) || !finite(m.tool_twist, 6) ||
      !std::isfinite(m.constraint_residual) || !finite(m.goal_position_error, 3) ||
      !finite(m.goal_orientation_error, 3))
    return false;
  for (const uvms_msgs::pose_t& p : m.tool_pose_per_arm)
    if (!finite(p)) return false;
  return true;
}

template <class M>
bool decodeGuarded(M& m, const char* type, const void* data, std::size_t size, std::string& why) noexcept {
  try {
    if (data == nullptr || size > std::size_t(INT_MAX) || m.decode(data, 0, int(size)) != int(size)) {
      why = std::string("cannot decode ") + type + " (wrong type, truncated or trailing bytes)";
      return false;
    }
  } catch (const std::exception& e) {
    why = std::string("cannot decode ") + type + " (" + e.what() + ": bad array count)";
    return false;
  } catch (...) {
    why = std::string("cannot decode ") + type;
    return false;
  }
  if (!finiteFields(m)) {
    why = std::string("non-finite number in ") + type;
    return false;
  }
  return true;
}

}  // namespace uvms::daemon::detail
