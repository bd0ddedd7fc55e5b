// Start placement of a cooperating agent (the scenarios' choice, config/README.md): the vehicle starts
// where its arm, at the nominal posture q0, holds the object at wTo through the grasp tool_to_object
// (the object frame seen from the tool frame, agent.hpp AgentConfig).
#pragma once
#include "uvms/core/types.hpp"
#include "uvms/model/uvms_model.hpp"

namespace uvms::coop {

// tool_to_object of a grasp rotated by yaw [rad] about the object z axis.
Isometry graspRotation(double yaw) noexcept;

// The start state: q = q0, wTv such that wTt tTo = wTo. Throws std::invalid_argument if the kinematics
// cannot be evaluated at q0 or the model has no arm (configuration time).
UvmsState graspStartState(const UvmsModel& m, const Isometry& wTo, const Isometry& toolToObject);

}  // namespace uvms::coop
