// The cost of LCM authentication (uvms/daemon/auth.hpp) for the messages of one cycle of a cooperating
// uvmsd with one partner at 100 Hz, on its LCM I/O thread:
//   verify in: navigation_t, lockstep_t, supervisor_command_t (10 Hz; counted every cycle), the
//              partner's coop_twist_mu_t and coop_scale_t (5 messages), and the echoes of our own two
//              exchange messages, which come back over multicast and are dropped on their claimed
//              sender id before any HMAC (LcmIo::authenticate);
//   sign out:  vehicle_state_t (7 joints, every cycle) and our coop_twist_mu_t and coop_scale_t (3).
// Real encoded messages; the replay window is updated as in the daemon. Per message: BM_Sign/BM_Verify
// by size. BM_CompactExchange: one compact packet of the slow-link encoding (uvms/coop/compact.hpp,
// compact_auth.hpp) per policy, encoded and signed by one agent, received (decoded, tag, window) by
// another. Run with
//   build/<dir>/bench/bench_auth --benchmark_repetitions=10 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <uvms_msgs/coop_scale_t.hpp>
#include <uvms_msgs/coop_twist_mu_t.hpp>
#include <uvms_msgs/lockstep_t.hpp>
#include <uvms_msgs/navigation_t.hpp>
#include <uvms_msgs/supervisor_command_t.hpp>
#include <uvms_msgs/vehicle_state_t.hpp>
#include <vector>

#include "uvms/coop/compact.hpp"
#include "uvms/coop/compact_auth.hpp"
#include "uvms/daemon/auth.hpp"

namespace {

using namespace uvms::daemon;
using Bytes = std::vector<std::uint8_t>;

template <class M>
Bytes encoded(const M& m) {
  Bytes b(std::size_t(m.getEncodedSize()));
  m.encode(b.data(), 0, int(b.size()));
  return b;
}

std::map<std::uint32_t, KeyBytes> keys() {
  std::map<std::uint32_t, KeyBytes> k;
  for (std::uint32_t id : {1u, 2u, kSupervisorId, kClockId, kNavigationIdBase + 1})
    k[id] = KeyBytes(32, std::uint8_t(id * 7 + 1));
  return k;
}

struct Cycle {
  MessageAuth self{keys(), 1, 1}, partner{keys(), 2, 1}, supervisor{keys(), kSupervisorId, 1},
      clock{keys(), kClockId, 1}, navigation{keys(), kNavigationIdBase + 1, 1};
  Bytes nav, tick, command, twist, scale, state;
  Cycle() {
    uvms_msgs::navigation_t n{};
    n.pose.orientation[0] = 1.0;
    nav = encoded(n);
    tick = encoded(uvms_msgs::lockstep_t{});
    uvms_msgs::supervisor_command_t c{};
    c.goal.orientation[0] = 1.0;
    command = encoded(c);
    twist = encoded(uvms_msgs::coop_twist_mu_t{});
    scale = encoded(uvms_msgs::coop_scale_t{});
    uvms_msgs::vehicle_state_t v{};
    v.n_arms = 1;
    v.arm_dof = {7};
    v.n_q = 7;
    v.q.assign(7, 0.1);
    v.qdot.assign(7, 0.0);
    state = encoded(v);
  }
};

// The incoming messages are signed once; each iteration verifies them (the tag's cost does not depend
// on the sequence number) and enters them into the replay window with a new sequence number, as the
// next cycle's messages would be.
void BM_AuthCycle(benchmark::State& st) {
  Cycle c;
  Bytes out;
  struct Incoming {
    MessageAuth* from;
    std::string channel;
    const Bytes* msg;
    Bytes wire;
  };
  std::vector<Incoming> in = {{&c.navigation, "UVMS_NAV", &c.nav, {}},
                              {&c.clock, "UVMS_CLOCK", &c.tick, {}},
                              {&c.supervisor, "UVMS_SUPERVISOR", &c.command, {}},
                              {&c.partner, "COOP_BAR_TWIST_MU", &c.twist, {}},
                              {&c.partner, "COOP_BAR_SCALE", &c.scale, {}},
                              {&c.self, "COOP_BAR_TWIST_MU", &c.twist, {}},  // our echoes
                              {&c.self, "COOP_BAR_SCALE", &c.scale, {}}};
  for (Incoming& m : in) m.from->sign(m.channel, m.msg->data(), m.msg->size(), m.wire);
  std::int64_t rejected = 0;
  std::uint64_t seq = std::uint64_t(2) << 32;
  for (auto _ : st) {
    ++seq;
    for (Incoming& m : in) {  // receive side: our echoes dropped, else tag, then the replay window
      std::uint32_t claimed = 0;
      if (c.self.claimedSender(m.wire.data(), m.wire.size(), claimed) && claimed == c.self.ownId()) continue;
      Verified v;
      if (c.self.verify(m.channel, m.wire.data(), m.wire.size(), v) != AuthResult::Ok) ++rejected;
      v.seq = seq;
      if (!c.self.accept(m.channel, v)) ++rejected;
    }
    // send side
    c.self.sign("UVMS_STATE_1", c.state.data(), c.state.size(), out);
    benchmark::DoNotOptimize(out.data());
    c.self.sign("COOP_BAR_TWIST_MU", c.twist.data(), c.twist.size(), out);
    benchmark::DoNotOptimize(out.data());
    c.self.sign("COOP_BAR_SCALE", c.scale.data(), c.scale.size(), out);
    benchmark::DoNotOptimize(out.data());
  }
  if (rejected) st.SkipWithError("authentic message rejected");
  st.counters["verified_per_cycle"] = double(in.size() - 2);
  st.counters["signed_per_cycle"] = 3;
}
BENCHMARK(BM_AuthCycle)->Unit(benchmark::kMicrosecond);

void BM_Sign(benchmark::State& st) {
  MessageAuth a(keys(), 1, 1);
  Bytes msg(std::size_t(st.range(0)), 0x5a), out;
  for (auto _ : st) {
    a.sign("UVMS_STATE", msg.data(), msg.size(), out);
    benchmark::DoNotOptimize(out.data());
  }
  st.SetBytesProcessed(st.iterations() * st.range(0));
}
BENCHMARK(BM_Sign)->Arg(34)->Arg(300)->Arg(1500)->Unit(benchmark::kMicrosecond);

void BM_Verify(benchmark::State& st) {
  MessageAuth a(keys(), 1, 1), b(keys(), 2, 1);
  Bytes msg(std::size_t(st.range(0)), 0x5a), out;
  a.sign("UVMS_STATE", msg.data(), msg.size(), out);
  for (auto _ : st) {
    Verified v;
    benchmark::DoNotOptimize(b.verify("UVMS_STATE", out.data(), out.size(), v));
  }
  st.SetBytesProcessed(st.iterations() * st.range(0));
}
BENCHMARK(BM_Verify)->Arg(34)->Arg(300)->Arg(1500)->Unit(benchmark::kMicrosecond);

void BM_CompactExchange(benchmark::State& st) {
  using namespace uvms::coop;
  const PolicyKind policy = PolicyKind(st.range(0));
  std::map<std::uint32_t, KeyBytes> k{{1, KeyBytes(32, 1)}, {2, KeyBytes(32, 2)}};
  CompactAuth tx(k, 1, kCompactDefaultTagBytes), rx(k, 2, kCompactDefaultTagBytes);
  tx.addChannel("COOP_OBJ_C");
  rx.addChannel("COOP_OBJ_C");
  const CompactLayout layout;
  CompactPacket p, out;
  p.agent_id = 1;
  p.has_proposal = true;
  p.xdot << 0.1, -0.2, 0.05, 0.01, 0.0, -0.02;
  p.mu = 0.3;
  p.scale = 0.9;
  std::uint8_t buf[kCompactMaxBytes];
  int rejected = 0;
  for (auto _ : st) {
    ++p.slot;
    ++p.seq;
    const int n = encodeCompact(layout, policy, p, buf, kCompactMaxBytes);
    tx.sign(0, p.slot, buf, n);
    rejected += rx.receive(0, layout, policy, buf, n, p.slot, out) != CompactStatus::Ok;
    benchmark::DoNotOptimize(out.xdot.data());
  }
  st.counters["bytes"] = compactSize(layout, policy, true, false, false);
  st.counters["rejected"] = rejected;
  st.SetLabel(policyName(policy));
}
BENCHMARK(BM_CompactExchange)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
