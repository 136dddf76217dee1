"""lerobot-ariel: ARIEL (Walke et al., CoRL 2022) as a LeRobot plug-in.

Importing this package registers with LeRobot and gymnasium:
- the env config type ``ariel_widowx`` (``--env.type=ariel_widowx``),
- the gymnasium env ``gym_ariel_widowx/PickPlace-v0``,
- the policy type ``ariel`` (``--policy.type=ariel``).
"""

__version__ = "0.1.0"

from lerobot_ariel import envs  # noqa: E402,F401  (registers the env)
from lerobot_ariel.policies import ariel  # noqa: E402,F401  (registers the policy)
