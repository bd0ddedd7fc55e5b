// The C++ CANopen master against the Python drive simulator (uvms.hil.drives: canopen LocalNodes on
// python-can) over the python-can udp_multicast bus, in real time, inside a private network namespace
// created by the test: start-up by SDO, CSV motion in rad through the arm/thruster axis groups, EMCY
// fault and reset, heartbeat loss, invalid position, bus garbage. Both processes run on a shared, often
// loaded machine (or inside user-mode Linux): every check waits for its condition with a generous
// deadline and none measures progress against the wall clock.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "../can/netns.hpp"
#include "uvms/can/bus.hpp"
#include "uvms/canopen/axis_group.hpp"
#include "uvms/canopen/master.hpp"

using namespace uvms;
using namespace uvms::canopen;

namespace {

double now() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct PythonDrives {
  pid_t pid = -1;
  int in = -1;   // our end of its stdin
  int out = -1;  // our end of its stdout
  ~PythonDrives() {
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
    }
  }
  bool start(const std::string& bus) {
    int pin[2], pout[2];
    if (::pipe(pin) != 0 || ::pipe(pout) != 0) return false;
    pid = ::fork();
    if (pid == 0) {
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      ::dup2(pin[0], 0);
      ::dup2(pout[1], 1);
      ::close(pin[1]);
      ::close(pout[0]);
      const std::string root = UVMS_SOURCE_DIR;
      const std::string py = root + "/.venv/bin/python";
      ::setenv("PYTHONPATH", (root + "/python").c_str(), 1);
      ::execl(py.c_str(), py.c_str(), "-m", "uvms.hil.drives", "--bus", bus.c_str(), "--joint",
              "1,10000,10000,0,0.5", "--joint", "2,10000,10000,100,-0.2", "--thruster", "11,9.5492965855,0.1",
              static_cast<char*>(nullptr));
      ::_exit(127);
    }
    ::close(pin[0]);
    ::close(pout[1]);
    in = pin[1];
    out = pout[0];
    ::fcntl(out, F_SETFL, ::fcntl(out, F_GETFL) | O_NONBLOCK);
    return pid > 0;
  }
  void command(const std::string& line) {
    const std::string l = line + "\n";
    if (::write(in, l.data(), l.size()) != static_cast<ssize_t>(l.size()))
      std::fprintf(stderr, "write failed\n");
  }
  std::string output;
  void pump() {
    char buf[512];
    ssize_t n;
    while ((n = ::read(out, buf, sizeof(buf))) > 0) output.append(buf, static_cast<std::size_t>(n));
  }
};

// The whole scenario on one bus URL; returns 0 or a failure code (prints the failed check).
int masterAgainstPythonDrives(const std::string& url) {
  {
    const bool userspace = url.rfind("udpmc:", 0) == 0;
    PythonDrives py;
    NETNS_CHECK(py.start(url));
    for (int i = 0; i < 6000 && py.output.find("ready") == std::string::npos; ++i) {
      ::usleep(10000);
      py.pump();
    }
    NETNS_CHECK(py.output.find("ready 3 drives") != std::string::npos);

    auto bus = can::openBus(url);
    MasterConfig mc;
    mc.cycle_period = 0.01;
    mc.sdo_timeout = 0.1;
    mc.boot_wait = 0.5;
    for (int id : {1, 2, 11}) {
      DriveConfig d;
      d.name = "node" + std::to_string(id);
      d.node_id = static_cast<std::uint8_t>(id);
      d.heartbeat_period_ms = 20;
      d.heartbeat_timeout = 0.15;
      d.expected_device_type = 0x00020192;
      mc.drives.push_back(d);
    }
    Master master(*bus, mc);
    ArmDriver arm(master, {0, 1},
                  {AxisConversion{"j1", 10000, 0, 10000, 1.0, -3, 3},
                   AxisConversion{"j2", 10000, 100, 10000, 1.0, -3, 3}});
    ThrusterDriver thr(master, {2}, {AxisConversion{"t1", 1.0, 0, 9.5492965855, 380.0}});
    Vector q(2), qd = Vector::Zero(2), w(1), wd = Vector::Zero(1);

    const double t0 = now();
    double next = t0;
    auto cycle = [&] {
      next += mc.cycle_period;
      timespec ts{};
      ts.tv_sec = static_cast<time_t>(next);
      ts.tv_nsec = static_cast<long>((next - std::floor(next)) * 1e9);
      ::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
      const double t = now() - t0;
      master.receive(t);
      arm.writeVelocities(qd, true);
      thr.writeVelocities(wd, true);
      master.transmit(t);
      py.pump();
      return t;
    };
    auto until = [&](auto pred, double seconds) {
      const double end = now() + seconds;
      while (now() < end) {
        cycle();
        if (pred()) return true;
      }
      return false;
    };
    master.start(0.0);
    const bool up = until([&] { return arm.allOperational() && thr.allOperational(); }, 60.0);
    if (!up)
      for (std::size_t i = 0; i < 3; ++i)
        std::fprintf(stderr, "drive %zu: config %s nmt %s state %s abort %08x at %04x:%d\n", i,
                     toString(master.status(i).config), toString(master.status(i).nmt),
                     cia402::toString(master.status(i).state), master.status(i).sdo_abort_code,
                     master.status(i).sdo_failed_index, master.status(i).sdo_failed_subindex);
    NETNS_CHECK(up);
    NETNS_CHECK(arm.readPositions(q) == Status::Ok);
    NETNS_CHECK(std::fabs(q[0] - 0.5) < 1e-4 && std::fabs(q[1] + 0.2) < 1e-4);

    // CSV motion: joint 1 at 0.2 rad/s until it has moved 0.2 rad (the drive reports the commanded
    // speed meanwhile), joint 2 still; thruster at 100 rad/s.
    qd << 0.2, 0.0;
    wd << 100.0;
    Vector qdot(2);
    const double ta = now();
    NETNS_CHECK(until([&] { return arm.readPositions(q) == Status::Ok && q[0] >= 0.7; }, 60.0));
    std::fprintf(stderr, "joint 1 moved 0.2 rad at 0.2 rad/s in %.3f s of wall clock\n", now() - ta);
    NETNS_CHECK(arm.readVelocities(qdot) == Status::Ok);
    NETNS_CHECK(std::fabs(qdot[0] - 0.2) < 1e-3 && std::fabs(qdot[1]) < 1e-3);
    NETNS_CHECK(std::fabs(q[1] + 0.2) < 1e-4);
    NETNS_CHECK(until(
        [&] {
          thr.readVelocities(w);
          return std::fabs(w[0] - 100.0) < 5.0;
        },
        60.0));
    qd.setZero();
    wd.setZero();
    NETNS_CHECK(
        until([&] { return arm.readVelocities(qdot) == Status::Ok && std::fabs(qdot[0]) < 1e-3; }, 60.0));

    // EMCY fault on joint 2: reported, drive in Fault; after the cause is gone a fault reset recovers it.
    py.command("emcy 2 0x8611");
    NETNS_CHECK(until([&] { return master.status(1).emcy_active; }, 60.0));
    NETNS_CHECK(master.status(1).emcy_code == 0x8611);
    NETNS_CHECK(until([&] { return master.status(1).state == cia402::State::Fault; }, 60.0));
    NETNS_CHECK(arm.anyFaulted() && arm.firstFaulted() == 1);
    py.command("clear_fault 2");
    ::usleep(50000);
    master.requestFaultReset(1);
    NETNS_CHECK(until([&] { return arm.allOperational() && !arm.anyFaulted(); }, 60.0));

    // Heartbeat loss of joint 1, then recovery.
    py.command("stop_heartbeat 1");
    const double th = now();
    NETNS_CHECK(until([&] { return master.status(0).heartbeat_lost; }, 60.0));
    std::fprintf(stderr, "heartbeat loss detected after %.3f s (timeout 0.15)\n", now() - th);
    py.command("start_heartbeat 1");
    NETNS_CHECK(until([&] { return !master.status(0).heartbeat_lost && arm.allOperational(); }, 60.0));

    // Invalid (NaN) and out-of-range positions are rejected, valid ones accepted again.
    py.command("corrupt_position 1 nan");
    NETNS_CHECK(until([&] { return arm.readPositions(q) == Status::InvalidArgument; }, 60.0));
    NETNS_CHECK(!arm.positionValid(0) && arm.positionValid(1));
    // Back to valid, then out of range: rejected again (each step waits for the drive to apply it).
    py.command("corrupt_position 1");
    NETNS_CHECK(until([&] { return arm.readPositions(q) == Status::Ok; }, 60.0));
    py.command("corrupt_position 1 1073741824");
    NETNS_CHECK(until([&] { return arm.readPositions(q) == Status::InvalidArgument; }, 60.0));
    NETNS_CHECK(!arm.positionValid(0) && arm.positionValid(1));
    py.command("corrupt_position 1");
    NETNS_CHECK(until([&] { return arm.readPositions(q) == Status::Ok; }, 60.0));

    // Garbage on the bus: counted, the master keeps running.
    const can::BusCounters before = bus->counters();
    py.command("garbage");
    NETNS_CHECK(until(
        [&] {
          const can::BusCounters c = bus->counters();
          return c.error_frames >= before.error_frames + 3 &&
                 (userspace ? c.rx_malformed >= before.rx_malformed + 4
                            : c.rx_overruns >= before.rx_overruns + 3);  // CRTL_RX_OVERFLOW
        },
        60.0));
    NETNS_CHECK(arm.allOperational() && thr.allOperational());
    for (std::size_t i = 0; i < 3; ++i) NETNS_CHECK(master.status(i).pdo_malformed == 0u);
    NETNS_CHECK(master.txFailures() == 0u);

    py.command("quit");
    int status = 0;
    for (int i = 0; i < 6000; ++i) {
      if (::waitpid(py.pid, &status, WNOHANG) == py.pid) {
        py.pid = -1;
        return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? 0 : 3;
      }
      ::usleep(10000);
    }
    std::fprintf(stderr, "python drives did not exit\n");
    return 2;
  }
}

}  // namespace

void requireVenv() {
  const std::string python = std::string(UVMS_SOURCE_DIR) + "/.venv/bin/python";
  ASSERT_EQ(::access(python.c_str(), X_OK), 0) << python << " missing: run ./dev.sh build first";
}

TEST(PythonDrives, CppMasterRunsThemOverUdpMulticastInPrivateNetns) {
  requireVenv();
  EXPECT_EQ(
      uvms::testing::runInPrivateNetns([] { return masterAgainstPythonDrives("udpmc:239.74.163.2:43120"); }),
      0);
}

// Real SocketCAN where the kernel has it (user-mode Linux: tests/cpp/can/uml_can_tests.sh creates vcan0 and
// runs this; UVMS_TEST_VCAN names the interface); on kernels without CAN the bus refuses cleanly.
TEST(PythonDrives, CppMasterRunsThemOverSocketCanWhereTheKernelHasIt) {
  requireVenv();
  if (!can::socketCanSupported()) {
    EXPECT_THROW(can::openBus("socketcan:vcan0"), std::runtime_error);
    return;
  }
  const char* env = std::getenv("UVMS_TEST_VCAN");
  EXPECT_EQ(masterAgainstPythonDrives(std::string("socketcan:") + (env ? env : "vcan0")), 0);
}
