// Where a cooperating agent holds the object (algorithm.md 8.1: every agent's tool frame is the object
// frame up to a constant rotation). An agent grasps the object rotated by a yaw angle about the object's
// z axis; the scenario files (config/coop_2.yaml agents[].grasp_yaw_deg) and the daemon configuration
// (cooperation.grasp_yaw_deg) give that angle.
#pragma once
#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"
#include "uvms/model/uvms_model.hpp"

namespace uvms::coop {

// tTo: the object frame seen from the tool frame of an agent grasping with this yaw (a pure rotation,
// Rz(yaw)^T, about the tool origin).
Isometry toolToObjectForGraspYaw(double yaw_deg) noexcept;

// The vehicle pose wTv at which the agent's arm, at joint positions q, holds the object at wTo with
// this grasp: wTt = wTo tTo^-1 = wTv vTt(q). InvalidArgument / NonFiniteInput if the kinematics fail.
// Configuration time (allocates its kinematics workspace).
Status vehiclePoseHolding(const UvmsModel& model, ConstVectorRef q, const Isometry& wTo, double yaw_deg,
                          Isometry& wTv);

}  // namespace uvms::coop
