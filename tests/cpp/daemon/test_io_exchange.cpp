// The LCM I/O thread's side of cooperation and of phase commands: exchange bytes pass through the
// hand-off queues unchanged in both directions (the agent validates them), leave before the lockstep
// acknowledgement of their cycle, and SET_ACTION is resolved to an action of the mission or rejected.
#include <gtest/gtest.h>

#include <cstring>
#include <lcm/lcm-cpp.hpp>
#include <memory>
#include <string>
#include <uvms_msgs/lockstep_t.hpp>
#include <uvms_msgs/supervisor_command_t.hpp>
#include <vector>

#include "uvms/control/controller.hpp"
#include "uvms/daemon/config.hpp"
#include "uvms/daemon/handoff_link.hpp"
#include "uvms/daemon/lcm_io.hpp"

using namespace uvms;
using namespace uvms::daemon;

namespace {
const std::string kConfig = std::string(UVMS_SOURCE_DIR) + "/config";

struct Recorder {
  std::vector<std::string> channels;
  void onAny(const lcm::ReceiveBuffer*, const std::string& channel) { channels.push_back(channel); }
};

class ExchangeSink final : public coop::MessageSink {
 public:
  void onMessage(const char* channel, const uint8_t* data, int size) noexcept override {
    channels.emplace_back(channel);
    bytes.emplace_back(data, data + size);
  }
  std::vector<std::string> channels;
  std::vector<std::vector<uint8_t>> bytes;
};

class IoExchange : public ::testing::Test {
 protected:
  IoExchange() : ctl(kConfig + "/agent_coop.yaml"), io(std::make_unique<Handoff>()) {
    cfg = loadDaemonConfig(kConfig + "/uvmsd_coop.yaml");
    cfg.lcm.url = "memq://";
    cfg.lockstep = true;
    lcm = std::make_unique<LcmIo>(cfg, *io, clock, &lockstep, ctl, LoopInfo{});
  }
  control::Controller ctl;
  std::unique_ptr<Handoff> io;
  DaemonConfig cfg;
  ManualClock clock;
  LockstepClock lockstep;
  std::unique_ptr<LcmIo> lcm;
};
}  // namespace

TEST_F(IoExchange, IncomingExchangeBytesReachTheAgentUnchanged) {
  const uint8_t bytes[] = {1, 2, 3, 4, 5, 250};
  lcm->handleRaw("COOP_BAR_TWIST_MU", bytes, sizeof(bytes));
  lcm->handleRaw("COOP_OTHER_TWIST_MU", bytes, sizeof(bytes));  // another object: not subscribed here
  std::vector<uint8_t> big(coop::kMaxMessageBytes + 1, 7);
  lcm->handleRaw("COOP_BAR_TWIST_EXT", big.data(), big.size());  // larger than any exchange message
  HandoffLink link(*io);
  ExchangeSink sink;
  EXPECT_EQ(link.receive(0.0, sink), 1);
  ASSERT_EQ(sink.channels.size(), 1u);
  EXPECT_EQ(sink.channels[0], "COOP_BAR_TWIST_MU");
  EXPECT_EQ(sink.bytes[0], std::vector<uint8_t>(bytes, bytes + sizeof(bytes)));
  EXPECT_EQ(lcm->counters().exchange_in.load(), 1);
  EXPECT_EQ(lcm->counters().rejected.load(), 1);  // the oversized one
}

TEST_F(IoExchange, OutgoingExchangeIsPublishedBeforeTheAckOfItsCycle) {
  Recorder rec;
  lcm->lcm().subscribe(".*", &Recorder::onAny, &rec);
  HandoffLink link(*io);
  const uint8_t bytes[] = {9, 8, 7};
  ASSERT_EQ(link.send("COOP_BAR_TWIST_MU", bytes, sizeof(bytes), 0.0), Status::Ok);
  LockstepAck a;
  a.seq = 1;
  ASSERT_TRUE(io->acks.push(a));
  ASSERT_EQ(link.send("COOP_BAR_SCALE", bytes, sizeof(bytes), 0.0), Status::Ok);  // a later cycle's
  lcm->flushOutgoing();
  while (lcm->lcm().handleTimeout(0) > 0) {
  }
  std::vector<std::string> got;
  for (const auto& c : rec.channels)
    if (c.rfind("COOP_", 0) == 0 || c == cfg.lcm.channels.clock_ack) got.push_back(c);
  ASSERT_GE(got.size(), 2u);
  EXPECT_EQ(got[0], "COOP_BAR_TWIST_MU");
  EXPECT_EQ(got.back(), cfg.lcm.channels.clock_ack);
  EXPECT_EQ(lcm->counters().exchange_out.load(), 2);
  EXPECT_EQ(link.counters().sent, 2u);
  EXPECT_EQ(link.counters().bytes_sent, 6u);
}

TEST_F(IoExchange, HandoffLinkRefusesWhatDoesNotFit) {
  HandoffLink link(*io);
  std::vector<uint8_t> big(coop::kMaxMessageBytes + 1, 1);
  EXPECT_NE(link.send("COOP_BAR_TWIST", big.data(), int(big.size()), 0.0), Status::Ok);
  const std::string longName(60, 'X');
  EXPECT_NE(link.send(longName.c_str(), big.data(), 4, 0.0), Status::Ok);
  int accepted = 0;
  for (int i = 0; i < 100; ++i) accepted += link.send("COOP_BAR_TWIST", big.data(), 8, 0.0) == Status::Ok;
  EXPECT_EQ(accepted, 64);  // the queue's capacity; the rest are counted, never blocking
  EXPECT_EQ(link.counters().dropped_overflow, 36u);
  EXPECT_EQ(link.counters().dropped_oversize, 2u);
}

TEST_F(IoExchange, SetActionIsResolvedToAnActionOfTheMission) {
  uvms_msgs::supervisor_command_t m{};
  m.agent_id = -1;
  m.command = uvms_msgs::supervisor_command_t::SET_ACTION;
  m.goal.orientation[0] = 1.0;
  m.action = ctl.actionName(0);
  std::vector<uint8_t> b(std::size_t(m.getEncodedSize()));
  m.encode(b.data(), 0, int(b.size()));
  lcm->handleRaw(cfg.lcm.channels.supervisor, b.data(), b.size());
  SupervisorSample s;
  ASSERT_TRUE(io->supervisor.pop(s));
  EXPECT_EQ(int(s.command), int(uvms_msgs::supervisor_command_t::SET_ACTION));
  EXPECT_EQ(s.action, 0);
  m.action = "NO_SUCH_PHASE";
  b.resize(std::size_t(m.getEncodedSize()));
  m.encode(b.data(), 0, int(b.size()));
  lcm->handleRaw(cfg.lcm.channels.supervisor, b.data(), b.size());
  EXPECT_FALSE(io->supervisor.pop(s));
  EXPECT_EQ(lcm->counters().rejected.load(), 1);
}
