// TelemetryLog: every cycle lands in the LCM log on the documented channels, decodes to the values
// written, and writing a cycle performs no heap allocation.
#include <gtest/gtest.h>

#include <cstdio>
#include <lcm/lcm-cpp.hpp>
#include <map>
#include <string>

#include "support/alloc_counter.hpp"
#include "support/temp_path.hpp"
#include "uvms/sim/telemetry.hpp"

namespace {

using uvms::sim::TelemetryLayout;
using uvms::sim::TelemetryLog;

TelemetryLayout layout(int arms) {
  TelemetryLayout l;
  l.agentId = 3;
  l.armDof.assign(arms, 7);
  l.toolEstimates = arms > 1 ? arms : 0;
  l.tasks = {{"joint_limits", "joint_limits", "JL", 7}, {"object", "object_pose", "OBJ", 6}};
  l.levels = {"JL", "OBJ", "damping"};
  return l;
}

std::string tmpPath(const char* name) {
  return uvms::testing::tempPath(name);
}

TEST(Telemetry, EveryCycleIsLoggedAndDecodes) {
  const std::string path = tmpPath("telemetry_roundtrip.lcm");
  const int N = 250;
  {
    TelemetryLog log(path, layout(2));
    log.mission.scenario = "dual";
    log.mission.dt = 0.01;
    ASSERT_EQ(log.writeMission(0), uvms::Status::Ok);
    for (int k = 0; k < N; ++k) {
      const double t = 0.01 * k;
      for (int i = 0; i < 14; ++i) log.vehicle.q[i] = k + 0.001 * i;
      log.vehicle.vehicle_pose.position[2] = -t;
      log.vehicle.constraint_residual = 1e-9 * k;
      log.tasks.tasks[1].error[5] = 2.0 * k;
      log.tasks.tasks[0].level_activation = 0.5;
      log.action.level_activation[1] = k / double(N);
      log.setActionNames(k < 100 ? "TRANSPORT" : "POSITIONING", k < 100 ? "" : "TRANSPORT");
      ASSERT_EQ(log.writeCycle(static_cast<int64_t>(k) * 10000, t), uvms::Status::Ok);
    }
    EXPECT_EQ(log.cyclesWritten(), N);
  }
  lcm::LogFile in(path, "r");
  ASSERT_TRUE(in.good());
  std::map<std::string, int> count;
  int64_t lastTs = -1;
  while (const lcm::LogEvent* ev = in.readNextEvent()) {
    ++count[ev->channel];
    EXPECT_GE(ev->timestamp, lastTs);
    lastTs = ev->timestamp;
    if (ev->channel == "UVMS_STATE") {
      uvms_msgs::vehicle_state_t m;
      ASSERT_EQ(m.decode(ev->data, 0, ev->datalen), ev->datalen);
      EXPECT_EQ(m.agent_id, 3);
      EXPECT_EQ(m.n_q, 14);
      EXPECT_EQ(m.n_tool_estimates, 2);
      EXPECT_DOUBLE_EQ(m.q[13], m.seq + 0.013);
      EXPECT_DOUBLE_EQ(m.vehicle_pose.position[2], -m.t);
      EXPECT_DOUBLE_EQ(m.constraint_residual, 1e-9 * m.seq);
      EXPECT_EQ(ev->timestamp, m.seq * 10000);
    } else if (ev->channel == "UVMS_TASKS") {
      uvms_msgs::task_state_t m;
      ASSERT_EQ(m.decode(ev->data, 0, ev->datalen), ev->datalen);
      ASSERT_EQ(m.n_tasks, 2);
      EXPECT_EQ(m.tasks[1].name, "object");
      EXPECT_EQ(m.tasks[1].level, "OBJ");
      EXPECT_EQ(m.tasks[0].rows, 7);
      EXPECT_DOUBLE_EQ(m.tasks[1].error[5], 2.0 * m.seq);
    } else if (ev->channel == "UVMS_ACTION") {
      uvms_msgs::action_state_t m;
      ASSERT_EQ(m.decode(ev->data, 0, ev->datalen), ev->datalen);
      EXPECT_EQ(m.action, m.seq < 100 ? "TRANSPORT" : "POSITIONING");
      EXPECT_EQ(m.previous_action, m.seq < 100 ? "" : "TRANSPORT");
      EXPECT_EQ(m.n_levels, 3);
    } else if (ev->channel == "UVMS_MISSION") {
      uvms_msgs::mission_info_t m;
      ASSERT_EQ(m.decode(ev->data, 0, ev->datalen), ev->datalen);
      EXPECT_EQ(m.scenario, "dual");
      EXPECT_EQ(m.n_q, 14);
    } else {
      ADD_FAILURE() << "unexpected channel " << ev->channel;
    }
  }
  EXPECT_EQ(count["UVMS_STATE"], N);
  EXPECT_EQ(count["UVMS_TASKS"], N);
  EXPECT_EQ(count["UVMS_ACTION"], N);
  EXPECT_EQ(count["UVMS_MISSION"], 1);
  std::remove(path.c_str());
}

TEST(Telemetry, WritingACycleDoesNotAllocate) {
  const std::string path = tmpPath("telemetry_alloc.lcm");
  TelemetryLog log(path, layout(1));
  ASSERT_EQ(log.writeMission(0), uvms::Status::Ok);  // first write sets up the FILE buffer
  ASSERT_EQ(log.writeCycle(0, 0.0), uvms::Status::Ok);
  const std::string a = "POSITIONING", b = "TRANSPORT";
  uvms::testing::AllocationCounter c;
  for (int k = 1; k < 500; ++k) {
    log.vehicle.q[0] = k;
    log.setActionNames(k % 2 ? a : b, k % 2 ? b : a);
    ASSERT_EQ(log.writeCycle(k * 10000, 0.01 * k), uvms::Status::Ok);
  }
  EXPECT_EQ(c.count(), 0u);
  std::remove(path.c_str());
}

TEST(Telemetry, AgentChannelSuffix) {
  EXPECT_EQ(uvms::sim::channelName(uvms::sim::kStateChannel, 2, true), "UVMS_STATE_2");
  EXPECT_EQ(uvms::sim::channelName(uvms::sim::kTasksChannel, 2, false), "UVMS_TASKS");
}

TEST(Telemetry, RejectsBadLayoutAndPath) {
  TelemetryLayout l = layout(1);
  l.armDof = {};
  EXPECT_THROW(TelemetryLog(tmpPath("x.lcm"), l), std::invalid_argument);
  l = layout(1);
  l.tasks[0].rows = 0;
  EXPECT_THROW(TelemetryLog(tmpPath("x.lcm"), l), std::invalid_argument);
  EXPECT_THROW(TelemetryLog("/nonexistent-dir/x.lcm", layout(1)), std::runtime_error);
}

TEST(Telemetry, PoseRoundTrip) {
  uvms::Isometry T = uvms::Isometry::Identity();
  T.linear() = Eigen::AngleAxisd(2.5, uvms::Vector3(1, -2, 0.5).normalized()).toRotationMatrix();
  T.translation() = uvms::Vector3(8, 5, 1);
  uvms_msgs::pose_t p;
  uvms::sim::toPose(T, p);
  EXPECT_GE(p.orientation[0], 0.0);
  EXPECT_LT((uvms::sim::fromPose(p).matrix() - T.matrix()).norm(), 1e-12);
}

}  // namespace
