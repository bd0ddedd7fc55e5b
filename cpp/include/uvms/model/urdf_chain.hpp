// URDF -> KDL chain between two named links (our own small urdfdom converter; Debian's kdl_parser
// pulls in ROS). Supported joints: revolute (one KDL segment each) and fixed (folded into the next
// segment's fixed transform). Anything else (continuous, prismatic, floating, planar) is rejected.
// Errors throw std::invalid_argument naming the file, the link/joint and the problem.
#pragma once
#include <kdl/chain.hpp>
#include <string>
#include <vector>

#include "uvms/core/types.hpp"

namespace uvms {

struct ArmChain {
  KDL::Chain chain;                      // base_link -> tip_link; one segment per revolute joint
  std::vector<std::string> joint_names;  // in chain order
  Vector q_min, q_max;                   // [rad] from <limit lower upper>
  Vector qdot_max;                       // [rad/s] from <limit velocity>
  std::string base_link, tip_link;
  // Fixed joints after the last revolute joint are folded into the last segment, so the chain's
  // tip frame is tip_link itself.
  int joints() const { return static_cast<int>(joint_names.size()); }
};

// Parse URDF text. `source` names the origin (file path) in error messages.
ArmChain parseUrdfChain(const std::string& urdf_xml, const std::string& base_link,
                        const std::string& tip_link, const std::string& source = "<string>");
// Read and parse a URDF file.
ArmChain loadUrdfChain(const std::string& urdf_file, const std::string& base_link,
                       const std::string& tip_link);

}  // namespace uvms
