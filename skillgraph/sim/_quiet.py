"""Keep pybullet's "pybullet build time" banner off stdout/stderr (it would corrupt --json)."""

import contextlib
import os
import sys


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


@contextlib.contextmanager
def quiet_fds():
    """Send file descriptors 1 and 2 to /dev/null inside the block (C-level prints included)."""
    try:
        saved = {fd: os.dup(fd) for fd in (1, 2)}
    except OSError:  # no real stdout/stderr: nothing to protect
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        for fd in saved:
            os.dup2(devnull, fd)
        yield
        _flush_c_stdio()  # what C printed sits in its stdio buffer until flushed
    finally:
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


with quiet_fds():
    import pybullet  # noqa: F401
