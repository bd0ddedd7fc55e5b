// CAN bus interface: URL parsing, the python-can udp_multicast wire format (byte-exact against bytes
// produced by python-can), the live udpmc backend in a private network namespace (delivery, own-frame
// filtering, malformed and error datagrams, overruns, allocation-free I/O, interoperation with python-can
// itself), and the SocketCAN backend (full test when the kernel has CAN, else the clean failure).
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "netns.hpp"
#include "support/alloc_counter.hpp"
#include "uvms/can/bus.hpp"
#include "uvms/can/udpmc_codec.hpp"

using uvms::Status;
using uvms::can::Bus;
using uvms::can::Frame;
using uvms::can::openBus;
namespace udpmc = uvms::can::udpmc;

namespace {

std::vector<char> fromHex(const std::string& hex) {
  std::vector<char> out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2)
    out.push_back(static_cast<char>(std::stoi(hex.substr(i, 2), nullptr, 16)));
  return out;
}

// Produced by python-can 4.6 pack_message(can.Message(timestamp=1.5, arbitration_id=0x181,
// is_extended_id=False, data=bytes([0x27, 6, 0x10, 0x20, 0x30, 0x40]))).
const char* kPyData =
    "8ba974696d657374616d70cb3ff8000000000000ae6172626974726174696f6e5f6964cd0181ae69735f657874656e6465645f"
    "6964c2af69735f72656d6f74655f6672616d65c2ae69735f6572726f725f6672616d65c2a76368616e6e656cc0a3646c6306a4"
    "64617461c406270610203040a569735f6664c2ae626974726174655f737769746368c2b56572726f725f73746174655f696e64"
    "696361746f72c2";
// pack_message(can.Message(timestamp=0.0, arbitration_id=0x1ABCDE01, is_extended_id=True,
// is_remote_frame=True, dlc=4)).
const char* kPyRemote =
    "8ba974696d657374616d70cb0000000000000000ae6172626974726174696f6e5f6964ce1abcde01ae69735f657874656e6465"
    "645f6964c3af69735f72656d6f74655f6672616d65c3ae69735f6572726f725f6672616d65c2a76368616e6e656cc0a3646c63"
    "04a464617461c400a569735f6664c2ae626974726174655f737769746368c2b56572726f725f73746174655f696e6469636174"
    "6f72c2";

Frame makeFrame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes, std::uint32_t flags = 0) {
  Frame f;
  f.id = id;
  f.flags = flags;
  f.dlc = static_cast<std::uint8_t>(bytes.size());
  std::size_t i = 0;
  for (auto b : bytes) f.data[i++] = b;
  return f;
}

bool sameFrame(const Frame& a, const Frame& b) {
  return a.id == b.id && a.dlc == b.dlc && a.flags == b.flags &&
         ((a.flags & Frame::kRemote) || std::memcmp(a.data, b.data, a.dlc) == 0);
}

// Receive with a wall-clock deadline (test side only; the bus itself never blocks).
bool receiveWithin(Bus& bus, Frame& f, int ms) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
  while (std::chrono::steady_clock::now() < end) {
    if (bus.receive(f)) return true;
    pollfd p{bus.fd(), POLLIN, 0};
    ::poll(&p, 1, 5);
  }
  return false;
}

int rawSend(const char* group, int port, const void* data, std::size_t n) {
  const int s = ::socket(AF_INET, SOCK_DGRAM, 0);
  unsigned char ttl = 0;
  ::setsockopt(s, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof(ttl));
  sockaddr_in d{};
  d.sin_family = AF_INET;
  d.sin_port = htons(static_cast<std::uint16_t>(port));
  ::inet_pton(AF_INET, group, &d.sin_addr);
  const auto r = ::sendto(s, data, n, 0, reinterpret_cast<sockaddr*>(&d), sizeof(d));
  ::close(s);
  return static_cast<int>(r);
}

}  // namespace

TEST(UdpmcCodec, EncodeIsByteIdenticalToPythonCan) {
  const Frame f = makeFrame(0x181, {0x27, 0x06, 0x10, 0x20, 0x30, 0x40});
  char buf[udpmc::kMaxDatagram];
  const std::size_t n = udpmc::encode(f, 1.5, buf, sizeof(buf));
  const auto want = fromHex(kPyData);
  ASSERT_EQ(n, want.size());
  EXPECT_EQ(0, std::memcmp(buf, want.data(), n));

  Frame r;
  r.id = 0x1ABCDE01;
  r.dlc = 4;
  r.flags = Frame::kExtended | Frame::kRemote;
  const std::size_t n2 = udpmc::encode(r, 0.0, buf, sizeof(buf));
  const auto want2 = fromHex(kPyRemote);
  ASSERT_EQ(n2, want2.size());
  EXPECT_EQ(0, std::memcmp(buf, want2.data(), n2));
}

TEST(UdpmcCodec, DecodesPythonCanDatagrams) {
  const auto d = fromHex(kPyData);
  Frame f;
  ASSERT_EQ(udpmc::decode(d.data(), d.size(), f), udpmc::DecodeResult::Frame);
  EXPECT_TRUE(sameFrame(f, makeFrame(0x181, {0x27, 0x06, 0x10, 0x20, 0x30, 0x40})));
  EXPECT_DOUBLE_EQ(f.timestamp, 1.5);
  const auto r = fromHex(kPyRemote);
  ASSERT_EQ(udpmc::decode(r.data(), r.size(), f), udpmc::DecodeResult::Frame);
  EXPECT_EQ(f.id, 0x1ABCDE01u);
  EXPECT_EQ(f.dlc, 4);
  EXPECT_EQ(f.flags, Frame::kExtended | Frame::kRemote);
}

TEST(UdpmcCodec, RejectsMalformedAndFlagsErrorAndFd) {
  const auto good = fromHex(kPyData);
  Frame f;
  // Every truncation of a valid datagram is malformed, never a crash or a frame.
  for (std::size_t n = 0; n < good.size(); ++n)
    EXPECT_EQ(udpmc::decode(good.data(), n, f), udpmc::DecodeResult::Malformed) << n;
  // Trailing garbage.
  auto longer = good;
  longer.push_back('\x01');
  EXPECT_EQ(udpmc::decode(longer.data(), longer.size(), f), udpmc::DecodeResult::Malformed);
  // Not a map.
  const char arr[] = {'\x91', '\x01'};
  EXPECT_EQ(udpmc::decode(arr, sizeof(arr), f), udpmc::DecodeResult::Malformed);
  // DLC disagreeing with data length (flip dlc 6 -> 5: "a3 646c63 06").
  auto bad = good;
  for (std::size_t i = 0; i + 4 < bad.size(); ++i)
    if (std::memcmp(&bad[i],
                    "\xa3"
                    "dlc\x06",
                    5) == 0)
      bad[i + 4] = 5;
  EXPECT_EQ(udpmc::decode(bad.data(), bad.size(), f), udpmc::DecodeResult::Malformed);
  // Error frame and FD frame.
  Frame e = makeFrame(0x004, {0, 0, 0, 0, 0, 0, 0, 0}, Frame::kError);
  char buf[udpmc::kMaxDatagram];
  std::size_t n = udpmc::encode(e, 0.0, buf, sizeof(buf));
  EXPECT_EQ(udpmc::decode(buf, n, f), udpmc::DecodeResult::ErrorFrame);
  auto fd = good;
  for (std::size_t i = 0; i + 6 < fd.size(); ++i)
    if (std::memcmp(&fd[i], "\xa5is_fd", 6) == 0) fd[i + 6] = '\xc3';
  EXPECT_EQ(udpmc::decode(fd.data(), fd.size(), f), udpmc::DecodeResult::FdFrame);
  // Invalid frames are not encoded.
  Frame big;
  big.dlc = 9;
  EXPECT_EQ(udpmc::encode(big, 0.0, buf, sizeof(buf)), 0u);
  EXPECT_EQ(udpmc::encode(makeFrame(1, {}), 0.0, buf, 10), 0u);
}

TEST(BusUrl, MalformedUrlsNameTheProblem) {
  auto msg = [](const std::string& url) -> std::string {
    try {
      openBus(url);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "no invalid_argument";
  };
  EXPECT_NE(msg("vcan0").find("expected socketcan:IFACE"), std::string::npos);
  EXPECT_NE(msg("tcp:foo").find("unknown scheme 'tcp'"), std::string::npos);
  EXPECT_NE(msg("udpmc:239.74.163.2").find("udpmc:GROUP:PORT"), std::string::npos);
  EXPECT_NE(msg("udpmc:239.74.163.2:x1").find("not a number"), std::string::npos);
  EXPECT_NE(msg("udpmc:239.74.163.2:70000").find("port"), std::string::npos);
  EXPECT_NE(msg("udpmc:10.0.0.1:43113").find("not a multicast address"), std::string::npos);
  EXPECT_NE(msg("udpmc:nohost:43113").find("not an IPv4 address"), std::string::npos);
  EXPECT_NE(msg("socketcan:").find("interface name"), std::string::npos);
  EXPECT_NE(msg("socketcan:an_interface_name_too_long").find("interface name"), std::string::npos);
}

// SocketCAN: where the kernel has CAN (user-mode Linux in CI), a full loopback test on the vcan
// interface named by UVMS_TEST_VCAN (default vcan0); where it has none (this VM), the documented failure.
TEST(SocketCan, RealInterfaceOrCleanFailure) {
  if (!uvms::can::socketCanSupported()) {
    try {
      openBus("socketcan:vcan0");
      FAIL() << "opening SocketCAN succeeded although socket(AF_CAN) fails";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("socket(AF_CAN)"), std::string::npos) << e.what();
    }
    return;
  }
  const char* env = std::getenv("UVMS_TEST_VCAN");
  const std::string url = std::string("socketcan:") + (env ? env : "vcan0");
  std::unique_ptr<Bus> a, b;
  ASSERT_NO_THROW(a = openBus(url)) << "kernel has CAN: this test needs the vcan interface of " << url;
  b = openBus(url);
  const Frame f = makeFrame(0x123, {1, 2, 3});
  const Frame x = makeFrame(0x1ABCDE01, {9, 8, 7, 6, 5, 4, 3, 2}, Frame::kExtended);
  Frame r;
  {
    uvms::testing::AllocationCounter c;
    EXPECT_EQ(a->send(f), Status::Ok);
    EXPECT_EQ(a->send(x), Status::Ok);
    EXPECT_EQ(c.count(), 0u);
  }
  ASSERT_TRUE(receiveWithin(*b, r, 10000));
  EXPECT_TRUE(sameFrame(r, f));
  ASSERT_TRUE(receiveWithin(*b, r, 10000));
  EXPECT_TRUE(sameFrame(r, x));
  EXPECT_FALSE(a->receive(r)) << "raw sockets do not receive their own frames by default";
  EXPECT_EQ(b->counters().rx_frames, 2u);
  EXPECT_EQ(a->counters().tx_frames, 2u);
  EXPECT_EQ(a->send(makeFrame(0x800, {})), Status::InvalidArgument);
  // An error frame (vcan passes CAN_ERR_FLAG frames written by a raw socket) is counted, not returned;
  // a controller RX overflow in it counts as an overrun.
  const int raw = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  ASSERT_GE(raw, 0);
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, url.c_str() + 10, IFNAMSIZ - 1);
  ASSERT_EQ(::ioctl(raw, SIOCGIFINDEX, &ifr), 0);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  ASSERT_EQ(::bind(raw, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  can_frame ef{};
  ef.can_id = CAN_ERR_FLAG | CAN_ERR_CRTL;
  ef.can_dlc = CAN_ERR_DLC;
  ef.data[1] = CAN_ERR_CRTL_RX_OVERFLOW;
  ASSERT_EQ(::write(raw, &ef, sizeof(ef)), static_cast<ssize_t>(sizeof(ef)));
  const Frame after = makeFrame(0x55, {5});
  can_frame df{};
  df.can_id = after.id;
  df.can_dlc = 1;
  df.data[0] = 5;
  ASSERT_EQ(::write(raw, &df, sizeof(df)), static_cast<ssize_t>(sizeof(df)));
  ::close(raw);
  ASSERT_TRUE(receiveWithin(*b, r, 10000));
  EXPECT_TRUE(sameFrame(r, after)) << "the error frame must be skipped, not returned";
  EXPECT_EQ(b->counters().error_frames, 1u);
  EXPECT_EQ(b->counters().last_error_class, static_cast<std::uint32_t>(CAN_ERR_CRTL));
  EXPECT_EQ(b->counters().rx_overruns, 1u);
}

// --- live udp multicast bus, each test in its own private network namespace -------------------------

TEST(UdpmcLive, DeliversFramesButNotOwnOnes) {
  const int rc = uvms::testing::runInPrivateNetns([] {
    auto a = openBus("udpmc:239.74.163.2:43113");
    auto b = openBus("udpmc:239.74.163.2:43113");
    const Frame f = makeFrame(0x181, {0x27, 0x06, 0x10, 0x20, 0x30, 0x40});
    const Frame x = makeFrame(0x1ABCDE01, {1}, Frame::kExtended);
    Frame rtr;
    rtr.id = 0x701;
    rtr.dlc = 1;
    rtr.flags = Frame::kRemote;
    Frame r;
    {
      uvms::testing::AllocationCounter c;
      NETNS_CHECK(a->send(f) == Status::Ok);
      NETNS_CHECK(a->send(x) == Status::Ok);
      NETNS_CHECK(a->send(rtr) == Status::Ok);
      NETNS_CHECK(c.count() == 0u);
    }
    NETNS_CHECK(receiveWithin(*b, r, 10000) && sameFrame(r, f));
    NETNS_CHECK(receiveWithin(*b, r, 10000) && sameFrame(r, x));
    NETNS_CHECK(receiveWithin(*b, r, 10000) && sameFrame(r, rtr));
    ::usleep(20000);
    NETNS_CHECK(!a->receive(r));  // own datagrams are filtered
    {
      uvms::testing::AllocationCounter c;
      NETNS_CHECK(b->send(f) == Status::Ok);
      NETNS_CHECK(receiveWithin(*a, r, 10000) && sameFrame(r, f));
      NETNS_CHECK(c.count() == 0u);
    }
    NETNS_CHECK(a->counters().tx_frames == 3u && a->counters().rx_frames == 1u);
    NETNS_CHECK(b->counters().tx_frames == 1u && b->counters().rx_frames == 3u);
    NETNS_CHECK(a->send(makeFrame(0x800, {})) == Status::InvalidArgument);
    return 0;
  });
  EXPECT_EQ(rc, 0);
}

TEST(UdpmcLive, CountsMalformedErrorFramesAndOverruns) {
  const int rc = uvms::testing::runInPrivateNetns([] {
    auto b = openBus("udpmc:239.74.163.2:43114");
    const char junk[] = "not msgpack at all";
    NETNS_CHECK(rawSend("239.74.163.2", 43114, junk, sizeof(junk)) > 0);
    char buf[udpmc::kMaxDatagram];
    const std::size_t n =
        udpmc::encode(makeFrame(0x020, {0, 0x04, 0, 0, 0, 0, 0, 0}, Frame::kError), 0.0, buf, sizeof(buf));
    NETNS_CHECK(rawSend("239.74.163.2", 43114, buf, n) > 0);
    const std::size_t m = udpmc::encode(makeFrame(0x100, {1, 2}), 0.0, buf, sizeof(buf));
    NETNS_CHECK(rawSend("239.74.163.2", 43114, buf, m) > 0);
    Frame r;
    NETNS_CHECK(receiveWithin(*b, r, 10000) && r.id == 0x100u);
    NETNS_CHECK(b->counters().rx_malformed == 1u);
    NETNS_CHECK(b->counters().error_frames == 1u);
    NETNS_CHECK(b->counters().last_error_class == 0x020u);
    NETNS_CHECK(b->counters().rx_frames == 1u);
    // Overrun: flood the receive queue without reading; the kernel drops and SO_RXQ_OVFL reports it.
    auto a = openBus("udpmc:239.74.163.2:43114");
    const int sent = 20000;
    int ok = 0;
    for (int i = 0; i < sent; ++i) {
      Frame f = makeFrame(0x200, {static_cast<std::uint8_t>(i), static_cast<std::uint8_t>(i >> 8)});
      if (a->send(f) == Status::Ok) ++ok;
    }
    std::uint64_t got = 0;
    while (receiveWithin(*b, r, 200)) ++got;
    std::fprintf(stderr, "flood: sent %d ok %d received %llu overruns %llu dropped %llu\n", sent, ok,
                 static_cast<unsigned long long>(got),
                 static_cast<unsigned long long>(b->counters().rx_overruns),
                 static_cast<unsigned long long>(a->counters().tx_dropped));
    // The kernel reports drops with the next datagram it queues: send one more after draining.
    NETNS_CHECK(a->send(makeFrame(0x201, {})) == Status::Ok);
    NETNS_CHECK(receiveWithin(*b, r, 10000) && r.id == 0x201u);
    ++got;
    std::fprintf(stderr, "after one more: received %llu overruns %llu\n",
                 static_cast<unsigned long long>(got),
                 static_cast<unsigned long long>(b->counters().rx_overruns));
    NETNS_CHECK(b->counters().rx_overruns > 0u);
    NETNS_CHECK(got + b->counters().rx_overruns == static_cast<std::uint64_t>(ok) + 1u);
    NETNS_CHECK(a->counters().tx_dropped + static_cast<std::uint64_t>(ok) ==
                static_cast<std::uint64_t>(sent));
    return 0;
  });
  EXPECT_EQ(rc, 0);
}

// Wire compatibility with python-can itself: a python-can udp_multicast bus (in a child process, same
// private namespace) echoes every frame we send with id ^ 0x400 (extended: ^ 0x10000000) and reversed
// data; we check what comes back, and that python received exactly what we encoded.
TEST(UdpmcLive, InteroperatesWithPythonCan) {
  const std::string python = std::string(UVMS_SOURCE_DIR) + "/.venv/bin/python";
  ASSERT_EQ(::access(python.c_str(), X_OK), 0) << python << " missing: run ./dev.sh build first";
  const int rc = uvms::testing::runInPrivateNetns([&python] {
    static const char* script = R"PY(
import can, time
bus = can.Bus(interface="udp_multicast", channel="239.74.163.2", port=43115, hop_limit=0)
hello = can.Message(arbitration_id=0x7E0, data=b"hi", is_extended_id=False)
started = False
last = 0.0
while True:
    if not started and time.monotonic() - last > 0.05:
        last = time.monotonic()
        bus.send(hello)
    m = bus.recv(0.05)
    if m is None:
        continue
    if m.arbitration_id == 0x7E0 or (not m.is_extended_id and m.arbitration_id & 0x400):
        continue  # our own messages (python-can udp_multicast receives what it sends)
    if m.is_extended_id and m.arbitration_id & 0x10000000:
        continue
    started = True
    if m.arbitration_id == 0x0FF:
        break
    rid = m.arbitration_id ^ (0x10000000 if m.is_extended_id else 0x400)
    bus.send(can.Message(arbitration_id=rid, is_extended_id=m.is_extended_id,
                         is_remote_frame=m.is_remote_frame, dlc=m.dlc, data=bytes(reversed(m.data))))
bus.shutdown()
)PY";
    const pid_t child = ::fork();
    if (child == 0) {
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlive the test
      ::execl(python.c_str(), python.c_str(), "-c", script, static_cast<char*>(nullptr));
      ::_exit(127);
    }
    struct Reaper {  // kill the echo on every early return
      pid_t pid;
      ~Reaper() {
        if (pid > 0) {
          ::kill(pid, SIGKILL);
          ::waitpid(pid, nullptr, 0);
        }
      }
    } reaper{child};
    auto bus = openBus("udpmc:239.74.163.2:43115");
    Frame r;
    bool hello = false;
    for (int i = 0; i < 400 && !hello; ++i) hello = receiveWithin(*bus, r, 25) && r.id == 0x7E0u;
    NETNS_CHECK(hello);
    NETNS_CHECK(r.dlc == 2 && r.data[0] == 'h' && r.data[1] == 'i');
    const Frame frames[] = {makeFrame(0x181, {1, 2, 3, 4, 5, 6, 7, 8}), makeFrame(0x000, {}),
                            makeFrame(0x0ABCDE01, {0xAA, 0x55}, Frame::kExtended), makeFrame(0x3FF, {0x80})};
    for (const Frame& f : frames) {
      NETNS_CHECK(bus->send(f) == Status::Ok);
      Frame back;
      bool got = false;
      for (int i = 0; i < 40 && !got; ++i) got = receiveWithin(*bus, back, 25) && back.id != 0x7E0u;
      NETNS_CHECK(got);
      const std::uint32_t want_id = f.id ^ ((f.flags & Frame::kExtended) ? 0x10000000u : 0x400u);
      NETNS_CHECK(back.id == want_id);
      NETNS_CHECK(back.flags == f.flags && back.dlc == f.dlc);
      for (int k = 0; k < f.dlc; ++k) NETNS_CHECK(back.data[k] == f.data[f.dlc - 1 - k]);
    }
    Frame rtr;
    rtr.id = 0x123;
    rtr.dlc = 3;
    rtr.flags = Frame::kRemote;
    NETNS_CHECK(bus->send(rtr) == Status::Ok);
    Frame back;
    bool got = false;
    for (int i = 0; i < 40 && !got; ++i) got = receiveWithin(*bus, back, 25) && back.id != 0x7E0u;
    NETNS_CHECK(got && back.id == (0x123u ^ 0x400u) && back.flags == Frame::kRemote && back.dlc == 3);
    NETNS_CHECK(bus->counters().rx_malformed == 0u);
    NETNS_CHECK(bus->send(makeFrame(0x0FF, {})) == Status::Ok);
    int status = 0;
    for (int i = 0; i < 3000; ++i) {
      if (::waitpid(child, &status, WNOHANG) == child) {
        reaper.pid = 0;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 3;
      }
      ::usleep(10000);
    }
    std::fprintf(stderr, "python-can echo did not exit\n");
    return 2;
  });
  EXPECT_EQ(rc, 0);
}
