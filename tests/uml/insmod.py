"""insmod for the UML guest without kmod: finit_module(2) on each module file, in order."""

import ctypes
import os
import sys

SYS_FINIT_MODULE = 313  # x86_64
EEXIST = 17

libc = ctypes.CDLL(None, use_errno=True)
for path in sys.argv[1:]:
    fd = os.open(path, os.O_RDONLY)
    try:
        if libc.syscall(SYS_FINIT_MODULE, fd, b"", 0) != 0:
            err = ctypes.get_errno()
            if err != EEXIST:
                print(f"insmod {path}: {os.strerror(err)}", file=sys.stderr)
                sys.exit(1)
    finally:
        os.close(fd)
