"""PyBullet simulation of the WidowX 250 pick-and-place scene."""

import os
from contextlib import contextmanager


@contextmanager
def quiet_native_output():
    """Silence what PyBullet's C code prints ("pybullet build time", "argv[0]=") on import and connect."""
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


with quiet_native_output():
    import pybullet  # noqa: F401
