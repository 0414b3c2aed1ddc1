"""The simulated world: scenes, the PyBullet physics world, the Panda, the robot API.

pybullet's C extension prints "pybullet build time: ..." to stdout when it is first imported, which would
corrupt `--json` output; importing it here with stdout pointed at stderr keeps stdout for results.
"""

import os as _os
import sys as _sys


def _import_pybullet_quietly() -> None:
    if "pybullet" in _sys.modules:
        return
    try:
        _sys.stdout.flush()
        saved = _os.dup(1)
    except (OSError, ValueError, AttributeError):
        import pybullet  # noqa: F401
        return
    try:
        _os.dup2(2, 1)
        import pybullet  # noqa: F401
    finally:
        _os.dup2(saved, 1)
        _os.close(saved)


_import_pybullet_quietly()
