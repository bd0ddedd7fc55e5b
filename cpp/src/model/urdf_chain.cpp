// Small urdfdom -> KDL::Chain converter (see urdf_chain.hpp).
#include "uvms/model/urdf_chain.hpp"

#include <urdf_parser/urdf_parser.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace uvms {

namespace {

KDL::Frame toKdl(const urdf::Pose& p) {
  return KDL::Frame(KDL::Rotation::Quaternion(p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w),
                    KDL::Vector(p.position.x, p.position.y, p.position.z));
}

const char* jointTypeName(int type) {
  switch (type) {
    case urdf::Joint::REVOLUTE:
      return "revolute";
    case urdf::Joint::CONTINUOUS:
      return "continuous";
    case urdf::Joint::PRISMATIC:
      return "prismatic";
    case urdf::Joint::FLOATING:
      return "floating";
    case urdf::Joint::PLANAR:
      return "planar";
    case urdf::Joint::FIXED:
      return "fixed";
    default:
      return "unknown";
  }
}

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw std::invalid_argument(source + ": " + what);
}

}  // namespace

ArmChain parseUrdfChain(const std::string& urdf_xml, const std::string& base_link,
                        const std::string& tip_link, const std::string& source) {
  urdf::ModelInterfaceSharedPtr model;
  try {
    model = urdf::parseURDF(urdf_xml);
  } catch (const std::exception& e) {
    fail(source, std::string("URDF parse error: ") + e.what());
  }
  if (!model) fail(source, "URDF parse error (malformed XML or invalid URDF, details printed by urdfdom)");
  if (base_link.empty()) fail(source, "base link name is empty");
  if (tip_link.empty()) fail(source, "tip link name is empty");
  if (!model->getLink(base_link)) fail(source, "link '" + base_link + "' (base link) does not exist");
  if (!model->getLink(tip_link)) fail(source, "link '" + tip_link + "' (tip link) does not exist");
  if (base_link == tip_link) fail(source, "base link and tip link are the same link '" + base_link + "'");

  // Walk from the tip up to the base.
  std::vector<urdf::JointConstSharedPtr> joints;  // tip -> base
  std::string link = tip_link;
  while (link != base_link) {
    const urdf::LinkConstSharedPtr l = model->getLink(link);
    if (!l->parent_joint) {
      fail(source, "link '" + tip_link + "' is not below link '" + base_link + "': the chain from '" +
                       tip_link + "' reaches the root link '" + link + "' without passing '" + base_link +
                       "' (broken chain)");
    }
    joints.push_back(l->parent_joint);
    link = l->parent_joint->parent_link_name;
  }

  ArmChain out;
  out.base_link = base_link;
  out.tip_link = tip_link;
  std::vector<double> qmin, qmax, vmax;
  KDL::Frame acc = KDL::Frame::Identity();  // fixed transform since the last revolute segment tip
  for (auto it = joints.rbegin(); it != joints.rend(); ++it) {
    const urdf::Joint& j = **it;
    const KDL::Frame origin = toKdl(j.parent_to_joint_origin_transform);
    if (j.type == urdf::Joint::FIXED) {
      acc = acc * origin;
      continue;
    }
    if (j.type != urdf::Joint::REVOLUTE) {
      fail(source, "joint '" + j.name + "' (parent link '" + j.parent_link_name + "', child link '" +
                       j.child_link_name + "') has unsupported type '" + jointTypeName(j.type) +
                       "': only revolute joints (and fixed joints, folded into segments) are supported");
    }
    if (j.mimic) fail(source, "joint '" + j.name + "': mimic joints are not supported");
    if (!j.limits) fail(source, "joint '" + j.name + "': revolute joint without <limit>");
    const double lo = j.limits->lower, hi = j.limits->upper, v = j.limits->velocity;
    if (!std::isfinite(lo) || !std::isfinite(hi) || !(lo < hi)) {
      std::ostringstream m;
      m << "joint '" << j.name << "': limit lower=" << lo << " must be < upper=" << hi;
      fail(source, m.str());
    }
    if (!std::isfinite(v) || !(v > 0.0)) {
      std::ostringstream m;
      m << "joint '" << j.name << "': limit velocity=" << v << " must be > 0";
      fail(source, m.str());
    }
    KDL::Vector axis(j.axis.x, j.axis.y, j.axis.z);
    const double an = axis.Norm();
    if (!(an > 1e-9) || !std::isfinite(an)) fail(source, "joint '" + j.name + "': zero or invalid axis");
    axis = axis / an;
    const KDL::Frame F = acc * origin;  // joint frame in the segment root frame
    out.chain.addSegment(
        KDL::Segment(j.child_link_name, KDL::Joint(j.name, F.p, F.M * axis, KDL::Joint::RotAxis), F));
    out.joint_names.push_back(j.name);
    qmin.push_back(lo);
    qmax.push_back(hi);
    vmax.push_back(v);
    acc = KDL::Frame::Identity();
  }
  if (out.joint_names.empty())
    fail(source, "chain '" + base_link + "' -> '" + tip_link + "' contains no revolute joint");
  if (acc != KDL::Frame::Identity()) {
    // Trailing fixed joints: fold into the last segment (its tip becomes tip_link).
    const KDL::Segment last = out.chain.segments.back();
    const KDL::Segment folded(last.getName(), last.getJoint(), last.pose(0.0) * acc);
    KDL::Chain rebuilt;
    for (unsigned i = 0; i + 1 < out.chain.getNrOfSegments(); ++i)
      rebuilt.addSegment(out.chain.getSegment(i));
    rebuilt.addSegment(folded);
    out.chain = rebuilt;
  }
  const auto n = static_cast<Eigen::Index>(qmin.size());
  out.q_min = Eigen::Map<const Vector>(qmin.data(), n);
  out.q_max = Eigen::Map<const Vector>(qmax.data(), n);
  out.qdot_max = Eigen::Map<const Vector>(vmax.data(), n);
  return out;
}

ArmChain loadUrdfChain(const std::string& urdf_file, const std::string& base_link,
                       const std::string& tip_link) {
  std::ifstream f(urdf_file);
  if (!f) fail(urdf_file, "cannot open URDF file");
  std::stringstream ss;
  ss << f.rdbuf();
  return parseUrdfChain(ss.str(), base_link, tip_link, urdf_file);
}

}  // namespace uvms
