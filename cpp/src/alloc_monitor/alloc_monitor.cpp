#include "uvms/alloc_monitor/alloc_monitor.hpp"

#include <cerrno>
#include <cstddef>

// glibc exports its allocator under __libc_* names; defining malloc & co. in the executable interposes
// them for the whole process, shared libraries included.
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}

namespace {
thread_local bool g_armed = false;
thread_local std::uint64_t g_thread = 0;
inline void note() noexcept {
  if (g_armed) {
    ++g_thread;
  }
}
}  // namespace

extern "C" {
void* malloc(std::size_t n) {
  note();
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  note();
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  note();
  return __libc_realloc(p, n);
}
void* memalign(std::size_t align, std::size_t n) {
  note();
  return __libc_memalign(align, n);
}
void* aligned_alloc(std::size_t align, std::size_t n) {
  note();
  return __libc_memalign(align, n);
}
int posix_memalign(void** out, std::size_t align, std::size_t n) {
  note();
  void* p = __libc_memalign(align, n);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
void free(void* p) {
  __libc_free(p);
}
}

namespace uvms::alloc_monitor {
void arm(bool on) noexcept {
  g_armed = on;
}
void resetThread() noexcept {
  g_thread = 0;
}
std::uint64_t threadCount() noexcept {
  return g_thread;
}
}  // namespace uvms::alloc_monitor
