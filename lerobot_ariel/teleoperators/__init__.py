"""LeRobot ``Teleoperator`` types that emit ARIEL's 7-D action (``dataset_schema.ROBOT_ACTION_NAMES``):
``ariel_spacemouse`` (a 3Dconnexion SpaceMouse through pyspacemouse; not ``spacemouse``, which a PyPI
plug-in owns), ``ariel_keyboard`` and ``ariel_scripted`` (the scripted policy driving ``widowx_sim``)."""

import logging
from contextlib import contextmanager


class _DropHeadlessPynputNotice(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith("Could not import pynput keyboard backend")


@contextmanager
def _quiet_headless_pynput():
    """LeRobot logs a multi-line INFO notice when pynput finds no display, at import of its keyboard modules.

    Registering ``ariel_keyboard`` imports them, so without this every ``lerobot-train`` / ``lerobot-eval`` on a
    headless machine would print that notice although stock LeRobot does not. The teleoperator itself still
    refuses to connect there with a one-line ``TeleopDeviceError`` saying what to use instead.
    """
    notice = _DropHeadlessPynputNotice()
    # lerobot.utils.keyboard_input logs on its own logger, teleop_keyboard on the root logger
    loggers = [logging.getLogger(), logging.getLogger("lerobot.utils.keyboard_input")]
    for logger in loggers:
        logger.addFilter(notice)
    try:
        yield
    finally:
        for logger in loggers:
            logger.removeFilter(notice)


with _quiet_headless_pynput():
    from . import ariel_keyboard  # noqa: F401 - registers --teleop.type=ariel_keyboard
from . import ariel_scripted, ariel_spacemouse  # noqa: F401, E402 - registers --teleop.type=...
