"""The simulated world: scenes, the PyBullet physics world, the Panda, the robot API.

pybullet's C extension prints "pybullet build time: ..." to stdout when it is first imported, which would
corrupt `--json` output and clutter every command; importing it here with the C-level stdout and stderr
pointed at the null device keeps it off both.
"""

import os as _os
import sys as _sys


def _flush_c_stdout() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _import_pybullet_quietly() -> None:
    if "pybullet" in _sys.modules:
        return
    try:
        _sys.stdout.flush()
        _sys.stderr.flush()
        saved = [_os.dup(1), _os.dup(2)]
    except (OSError, ValueError, AttributeError):
        import pybullet  # noqa: F401
        return
    null = _os.open(_os.devnull, _os.O_WRONLY)
    try:  # the banner goes to stdout, or to stderr on a terminal
        _os.dup2(null, 1)
        _os.dup2(null, 2)
        import pybullet  # noqa: F401
    finally:
        _flush_c_stdout()  # the banner sits in C's stdio buffer (fd 1 is not a terminal) until flushed
        for fd, copy in enumerate(saved, 1):
            _os.dup2(copy, fd)
            _os.close(copy)
        _os.close(null)


_import_pybullet_quietly()
