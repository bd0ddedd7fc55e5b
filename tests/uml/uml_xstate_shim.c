// LD_PRELOAD shim for Debian's user-mode Linux (linux.uml 6.1) on hosts with AMX.
//
// UML restores a guest process's FPU state with PTRACE_SETREGSET(NT_X86_XSTATE) and a 2696-byte buffer
// (legacy area, header, AVX and AVX-512 state). Host kernels require the *whole* user XSAVE buffer for
// that request (count == fpu_user_cfg.max_size, 11008 bytes with the AMX tile data) and answer EFAULT
// otherwise; UML then kills its init ("ptrace set fp regs failed, errno = 14", kernel panic).
//
// When, and only when, that request fails with EFAULT, this shim reads the tracee's full XSAVE buffer,
// overlays the bytes UML supplied (every component UML knows of: the AMX components lie beyond them and
// no guest process enables AMX) and writes the full buffer back. Every other ptrace call goes straight
// to glibc. The result is exactly what UML asked for; nothing changes on hosts where the call succeeds.
#define _GNU_SOURCE
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <stdarg.h>
#include <string.h>
#include <sys/ptrace.h>
#include <sys/types.h>
#include <sys/uio.h>

typedef long (*ptrace_fn)(int, pid_t, void*, void*);

static ptrace_fn real_ptrace(void) {
  static ptrace_fn fn;
  if (!fn) *(void**)&fn = dlsym(RTLD_NEXT, "ptrace");  // POSIX idiom (no object-to-function cast)
  return fn;
}

long ptrace(enum __ptrace_request request, ...) {
  va_list ap;
  va_start(ap, request);
  pid_t pid = va_arg(ap, pid_t);
  void* addr = va_arg(ap, void*);
  void* data = va_arg(ap, void*);
  va_end(ap);
  long rc = real_ptrace()((int)request, pid, addr, data);
  if (rc == -1 && errno == EFAULT && request == PTRACE_SETREGSET && (long)addr == NT_X86_XSTATE && data) {
    static __thread unsigned char full[65536] __attribute__((aligned(64)));
    const struct iovec* want = (const struct iovec*)data;
    struct iovec io = {full, sizeof full};
    if (real_ptrace()(PTRACE_GETREGSET, pid, (void*)NT_X86_XSTATE, &io) == -1) return -1;
    if (want->iov_len > io.iov_len) {
      errno = EFAULT;
      return -1;
    }
    memcpy(full, want->iov_base, want->iov_len);
    rc = real_ptrace()(PTRACE_SETREGSET, pid, (void*)NT_X86_XSTATE, &io);
  }
  return rc;
}
