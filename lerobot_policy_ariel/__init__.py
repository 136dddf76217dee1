"""LeRobot plug-in entry point: LeRobot imports the module named like the distribution.

Importing it imports :mod:`lerobot_ariel`, which registers every config type the package provides.
"""

import lerobot_ariel  # noqa: F401
from lerobot_ariel import __version__  # noqa: F401
