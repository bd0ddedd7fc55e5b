// The LCM I/O thread with authentication (uvms/daemon/auth.hpp): only authentic, new messages of the
// sender allowed on a channel reach the control thread, each refusal in its counter; goals outside the
// operating area are refused whole; what steers a partner (our vehicle_state_t) leaves signed.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>
#include <map>
#include <memory>
#include <string>
#include <uvms_msgs/daemon_status_t.hpp>
#include <uvms_msgs/lockstep_t.hpp>
#include <uvms_msgs/supervisor_command_t.hpp>
#include <uvms_msgs/vehicle_state_t.hpp>
#include <vector>

#include "uvms/control/controller.hpp"
#include "uvms/daemon/auth.hpp"
#include "uvms/daemon/config.hpp"
#include "uvms/daemon/lcm_io.hpp"

using namespace uvms;
using namespace uvms::daemon;
using uvms_msgs::supervisor_command_t;

namespace {
const std::string kConfig = std::string(UVMS_SOURCE_DIR) + "/config";

std::map<std::uint32_t, KeyBytes> keys() {
  return {{0, KeyBytes(32, 1)},
          {1, KeyBytes(32, 2)},
          {kSupervisorId, KeyBytes(32, 3)},
          {kNavigationIdBase, KeyBytes(32, 4)}};
}

std::vector<std::uint8_t> encodeCommand(std::int8_t command, bool has_goal = false, double x = 0.0) {
  supervisor_command_t m{};
  m.agent_id = 0;
  m.command = command;
  m.has_goal = has_goal;
  m.goal.position[0] = x;
  m.goal.orientation[0] = 1.0;
  std::vector<std::uint8_t> b(std::size_t(m.getEncodedSize()));
  m.encode(b.data(), 0, int(b.size()));
  return b;
}

struct Bytes {
  std::vector<std::vector<std::uint8_t>> got;
  void on(const lcm::ReceiveBuffer* r, const std::string&) {
    const auto* p = static_cast<const std::uint8_t*>(r->data);
    got.emplace_back(p, p + r->data_size);
  }
};

class IoAuth : public ::testing::Test {
 protected:
  IoAuth()
      : ctl(kConfig + "/mission_single.yaml"),
        io(std::make_unique<Handoff>()),
        daemon_auth(keys(), 0, 1),
        supervisor(keys(), kSupervisorId, 1),
        vehicle1(keys(), 1, 1) {
    cfg = loadDaemonConfig(kConfig + "/uvmsd_single.yaml");
    cfg.lcm.url = "memq://";
    cfg.operating_area.enabled = true;
    cfg.operating_area.min = Vector3(-100, -100, -100);
    cfg.operating_area.max = Vector3(100, 100, 100);
    lcm = std::make_unique<LcmIo>(cfg, *io, clock, nullptr, ctl, LoopInfo{}, &daemon_auth);
  }
  void send(MessageAuth& who, const std::vector<std::uint8_t>& msg,
            std::vector<std::uint8_t>* out = nullptr) {
    std::vector<std::uint8_t> b;
    who.sign(cfg.lcm.channels.supervisor, msg.data(), msg.size(), b);
    lcm->handleRaw(cfg.lcm.channels.supervisor, b.data(), b.size());
    if (out) *out = b;
  }
  int commandsQueued() {
    int n = 0;
    SupervisorSample s;
    while (io->supervisor.pop(s)) ++n;
    return n;
  }
  control::Controller ctl;
  std::unique_ptr<Handoff> io;
  DaemonConfig cfg;
  ManualClock clock;
  MessageAuth daemon_auth, supervisor, vehicle1;
  std::unique_ptr<LcmIo> lcm;
};
}  // namespace

TEST_F(IoAuth, OnlyAuthenticNewCommandsOfTheSupervisorAreTaken) {
  const std::vector<std::uint8_t> shutdown = encodeCommand(supervisor_command_t::SHUTDOWN);
  lcm->handleRaw(cfg.lcm.channels.supervisor, shutdown.data(), shutdown.size());  // unsigned
  EXPECT_EQ(lcm->counters().auth_bad_tag.load(), 1);
  send(vehicle1, shutdown);  // authentic, but a vehicle's key
  EXPECT_EQ(lcm->counters().auth_unauthorised.load(), 1);
  EXPECT_EQ(commandsQueued(), 0);
  std::vector<std::uint8_t> signed_run;
  send(supervisor, encodeCommand(supervisor_command_t::RUN), &signed_run);
  EXPECT_EQ(commandsQueued(), 1);
  send(supervisor, encodeCommand(supervisor_command_t::HOLD));
  EXPECT_EQ(commandsQueued(), 1);
  lcm->handleRaw(cfg.lcm.channels.supervisor, signed_run.data(), signed_run.size());  // replayed RUN
  EXPECT_EQ(lcm->counters().auth_replayed.load(), 1);
  std::vector<std::uint8_t> cut(signed_run.begin(), signed_run.end() - 5);  // truncated trailer
  lcm->handleRaw(cfg.lcm.channels.supervisor, cut.data(), cut.size());
  EXPECT_EQ(lcm->counters().auth_bad_tag.load(), 2);
  EXPECT_EQ(commandsQueued(), 0);
  EXPECT_EQ(lcm->counters().rejected.load(), 4);
}

TEST_F(IoAuth, GoalOutsideTheOperatingAreaIsRejectedWhole) {
  send(supervisor, encodeCommand(supervisor_command_t::SET_GOAL, true, 1e15));
  send(supervisor, encodeCommand(supervisor_command_t::RUN, true, 101.0));
  EXPECT_EQ(commandsQueued(), 0);
  EXPECT_EQ(lcm->counters().goals_rejected.load(), 2);
  send(supervisor, encodeCommand(supervisor_command_t::SET_GOAL, true, 99.0));
  EXPECT_EQ(commandsQueued(), 1);
}

TEST_F(IoAuth, DecodeFailuresOfAuthenticMessagesCountAsMalformed) {
  const std::vector<std::uint8_t> junk(40, 0x5a);
  send(supervisor, junk);
  EXPECT_EQ(lcm->counters().malformed.load(), 1);
  EXPECT_EQ(lcm->counters().auth_bad_tag.load(), 0);
}

TEST_F(IoAuth, PublishedStateIsSignedAndDecodable) {
  Bytes rec;
  lcm->lcm().subscribe(cfg.lcm.channels.state, &Bytes::on, &rec);
  CycleSample s{};
  s.t = 0.0;
  s.nq = ctl.model().nq();
  s.vehicle_orientation[0] = 1.0;
  s.tool_orientation[0] = 1.0;
  ASSERT_TRUE(io->cycles.push(s));
  lcm->flushOutgoing();
  while (lcm->lcm().handleTimeout(0) > 0) {
  }
  ASSERT_EQ(rec.got.size(), 1u);
  MessageAuth partner(keys(), 1, 1);
  Verified v;
  ASSERT_EQ(partner.verify(cfg.lcm.channels.state, rec.got[0].data(), rec.got[0].size(), v), AuthResult::Ok);
  EXPECT_EQ(v.sender, 0u);
  uvms_msgs::vehicle_state_t m;
  EXPECT_EQ(m.decode(rec.got[0].data(), 0, int(rec.got[0].size())), int(v.payload_size));
}

// Without authentication (uvmsd --insecure) the status says so and every text carries it.
TEST_F(IoAuth, InsecureStatusSaysSo) {
  LcmIo insecure(cfg, *io, clock, nullptr, ctl, LoopInfo{}, nullptr);
  struct Status {
    uvms_msgs::daemon_status_t last;
    int n = 0;
    void on(const lcm::ReceiveBuffer* r, const std::string&) {
      n += last.decode(r->data, 0, int(r->data_size)) > 0;
    }
  } st;
  insecure.lcm().subscribe(cfg.lcm.channels.status, &Status::on, &st);
  const std::vector<std::uint8_t> junk(40, 0x5a);
  insecure.handleRaw(cfg.lcm.channels.supervisor, junk.data(), junk.size());
  CycleSample s{};
  s.hold_reason = std::int8_t(HoldReason::Commanded);
  ASSERT_TRUE(io->cycles.push(s));
  insecure.flushOutgoing();
  while (insecure.lcm().handleTimeout(0) > 0) {
  }
  ASSERT_EQ(st.n, 1);
  EXPECT_TRUE(st.last.insecure);
  EXPECT_EQ(st.last.last_rejection.rfind("INSECURE: ", 0), 0u) << st.last.last_rejection;
  EXPECT_EQ(st.last.hold_reason.rfind("INSECURE: ", 0), 0u) << st.last.hold_reason;
  EXPECT_EQ(st.last.malformed, 1);
}

// A cooperating daemon: the partner's exchange messages reach the agent with the trailer stripped, our
// own echoes are dropped uncounted, a vehicle outside the team is unauthorised.
TEST(IoAuthExchange, PartnerMessagesPassOwnEchoesDropOthersAreRefused) {
  control::Controller ctl(kConfig + "/agent_coop.yaml");
  auto io = std::make_unique<Handoff>();
  DaemonConfig cfg = loadDaemonConfig(kConfig + "/uvmsd_coop.yaml");
  cfg.lcm.url = "memq://";
  ASSERT_EQ(cfg.agent_id, 1);
  ASSERT_EQ(cfg.cooperation.partners, std::vector<int>{2});
  std::map<std::uint32_t, KeyBytes> k = keys();
  k[2] = KeyBytes(32, 5);
  k[3] = KeyBytes(32, 6);
  MessageAuth own(k, 1, 1), partner(k, 2, 1), stranger(k, 3, 1);
  ManualClock clock;
  LockstepClock lockstep;
  LcmIo lcm(cfg, *io, clock, &lockstep, ctl, LoopInfo{}, &own);
  const std::string ch = "COOP_" + cfg.cooperation.object + "_SCALE";
  const std::vector<std::uint8_t> msg(14, 3);
  std::vector<std::uint8_t> b;
  partner.sign(ch, msg.data(), msg.size(), b);
  lcm.handleRaw(ch, b.data(), b.size());
  own.sign(ch, msg.data(), msg.size(), b);
  lcm.handleRaw(ch, b.data(), b.size());
  stranger.sign(ch, msg.data(), msg.size(), b);
  lcm.handleRaw(ch, b.data(), b.size());
  ExchangeRecord r;
  ASSERT_TRUE(io->exchange_in.pop(r));
  EXPECT_EQ(r.size, int(msg.size()));
  EXPECT_FALSE(io->exchange_in.pop(r));
  EXPECT_EQ(lcm.counters().auth_unauthorised.load(), 1);
  EXPECT_EQ(lcm.counters().rejected.load(), 1);  // the stranger only
}

// A lockstep tick signed by the clock but far ahead of the daemon's time is refused with its reason
// (one such tick would have the control thread run every cycle up to it at once); the clock's next real
// tick is then taken as if nothing had happened.
TEST(IoAuthLockstep, TickTooFarAheadIsRefusedAndTheNextRealTickTaken) {
  control::Controller ctl(kConfig + "/mission_single.yaml");
  auto io = std::make_unique<Handoff>();
  DaemonConfig cfg = loadDaemonConfig(kConfig + "/uvmsd_single.yaml");
  cfg.lcm.url = "memq://";
  cfg.max_tick_step_s = 1.0;
  std::map<std::uint32_t, KeyBytes> k = keys();
  k[kClockId] = KeyBytes(32, 7);
  MessageAuth own(k, 0, 1), clock_auth(k, kClockId, 1);
  ManualClock clock;
  LockstepClock lockstep;
  LcmIo lcm(cfg, *io, clock, &lockstep, ctl, LoopInfo{}, &own);
  auto tick = [&](std::int64_t seq, double t) {
    uvms_msgs::lockstep_t m{};
    m.seq = seq;
    m.agent_id = 0;
    m.t = t;
    m.utime = std::int64_t(t * 1e6);
    std::vector<std::uint8_t> raw(std::size_t(m.getEncodedSize())), b;
    m.encode(raw.data(), 0, int(raw.size()));
    clock_auth.sign(cfg.lcm.channels.clock, raw.data(), raw.size(), b);
    lcm.handleRaw(cfg.lcm.channels.clock, b.data(), b.size());
  };
  tick(1, 0.01);
  EXPECT_DOUBLE_EQ(lockstep.now(), 0.01);
  tick(2, 0.01 + 1e6);  // authentic, implausible
  EXPECT_DOUBLE_EQ(lockstep.now(), 0.01);
  EXPECT_EQ(lcm.counters().tick_too_far.load(), 1);
  EXPECT_EQ(lcm.counters().implausible.load(), 1);
  EXPECT_EQ(lcm.counters().rejected.load(), 1);
  tick(2, 0.02);  // the real tick with the same lockstep seq: the refusal left no trace
  EXPECT_DOUBLE_EQ(lockstep.now(), 0.02);
  tick(3, 0.52);  // within the bound: taken (a simulator may step by more than one cycle)
  EXPECT_DOUBLE_EQ(lockstep.now(), 0.52);
  EXPECT_EQ(lcm.counters().ticks.load(), 3);
  EXPECT_EQ(lcm.counters().rejected.load(), 1);
  LockstepAck a;
  int queued = 0;
  while (lcm.ticks().pop(a)) ++queued;
  EXPECT_EQ(queued, 3);
  // A daemon (re)started while the simulation runs: its first tick sets its time, however far ahead.
  LockstepClock joined;
  LcmIo late(cfg, *io, clock, &joined, ctl, LoopInfo{}, &own);
  MessageAuth clock_again(k, kClockId, 2);  // a later boot of the clock: above every sequence used so far
  uvms_msgs::lockstep_t m{};
  m.seq = 500;
  m.t = 4.56;
  m.utime = 4560000;
  std::vector<std::uint8_t> raw(std::size_t(m.getEncodedSize())), b;
  m.encode(raw.data(), 0, int(raw.size()));
  clock_again.sign(cfg.lcm.channels.clock, raw.data(), raw.size(), b);
  late.handleRaw(cfg.lcm.channels.clock, b.data(), b.size());
  EXPECT_DOUBLE_EQ(joined.now(), 4.56);
  EXPECT_EQ(late.counters().tick_too_far.load(), 0);
  EXPECT_EQ(late.counters().ticks.load(), 1);
}
