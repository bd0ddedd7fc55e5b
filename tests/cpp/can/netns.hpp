// Run a test body in a private network namespace (unprivileged: user + net namespace, as
// `unshare -rn`), with lo up, multicast on and 224.0.0.0/4 routed to lo, so multicast traffic of the
// test never reaches a real network. The body runs in a forked child; its return value is the exit code.
// Header-only test support shared by test_can and test_canopen.
#pragma once
#include <arpa/inet.h>
#include <fcntl.h>
#include <net/if.h>
#include <net/route.h>
#include <netinet/in.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

namespace uvms::testing {

inline bool writeFile(const char* path, const std::string& text) {
  const int fd = ::open(path, O_WRONLY);
  if (fd < 0) return false;
  const bool ok = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  ::close(fd);
  return ok;
}

// In the calling process: enter a fresh user+net namespace and set up lo. Returns "" or the error.
inline std::string enterPrivateNetns() {
  const uid_t uid = ::getuid();
  const gid_t gid = ::getgid();
  if (::unshare(CLONE_NEWUSER | CLONE_NEWNET) != 0)
    return std::string("unshare(CLONE_NEWUSER|CLONE_NEWNET): ") + std::strerror(errno);
  writeFile("/proc/self/setgroups", "deny");
  if (!writeFile("/proc/self/uid_map", "0 " + std::to_string(uid) + " 1\n")) return "uid_map";
  if (!writeFile("/proc/self/gid_map", "0 " + std::to_string(gid) + " 1\n")) return "gid_map";
  const int s = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (s < 0) return std::string("socket: ") + std::strerror(errno);
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, "lo", IFNAMSIZ - 1);
  if (::ioctl(s, SIOCGIFFLAGS, &ifr) != 0) return std::string("SIOCGIFFLAGS lo: ") + std::strerror(errno);
  ifr.ifr_flags = static_cast<short>(ifr.ifr_flags | IFF_UP | IFF_MULTICAST);
  if (::ioctl(s, SIOCSIFFLAGS, &ifr) != 0) return std::string("SIOCSIFFLAGS lo: ") + std::strerror(errno);
  rtentry rt{};
  auto* dst = reinterpret_cast<sockaddr_in*>(&rt.rt_dst);
  dst->sin_family = AF_INET;
  dst->sin_addr.s_addr = htonl(0xE0000000u);
  auto* mask = reinterpret_cast<sockaddr_in*>(&rt.rt_genmask);
  mask->sin_family = AF_INET;
  mask->sin_addr.s_addr = htonl(0xF0000000u);
  char dev[] = "lo";
  rt.rt_dev = dev;
  rt.rt_flags = RTF_UP;
  if (::ioctl(s, SIOCADDRT, &rt) != 0)
    return std::string("SIOCADDRT 224.0.0.0/4 dev lo: ") + std::strerror(errno);
  ::close(s);
  return "";
}

// Fork, enter the namespace in the child, run body(); returns the child's exit code (or 100 + signal).
// Setup errors are printed and give exit code 90.
template <class Body>
int runInPrivateNetns(Body body) {
  std::fflush(stdout);
  std::fflush(stderr);
  const pid_t pid = ::fork();
  if (pid < 0) return 91;
  if (pid == 0) {
    const std::string err = enterPrivateNetns();
    if (!err.empty()) {
      std::fprintf(stderr, "private network namespace: %s\n", err.c_str());
      std::fflush(stderr);
      ::_exit(90);
    }
    const int rc = body();
    std::fflush(stdout);
    std::fflush(stderr);
    ::_exit(rc);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 100 + WTERMSIG(status);
  return 92;
}

}  // namespace uvms::testing

// Check inside a child body: print and return a non-zero code on failure.
#define NETNS_CHECK(cond)                                                           \
  do {                                                                              \
    if (!(cond)) {                                                                  \
      std::fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
      return 1;                                                                     \
    }                                                                               \
  } while (0)
