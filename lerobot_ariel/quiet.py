"""Third-party noise that a normal run would print, cut to what a user needs to read.

Installed when ``lerobot_ariel`` is imported (so in our CLIs, in their spawned workers, and in LeRobot's CLIs,
which import the package as a plug-in before they build a config). Only messages known to be harmless are
touched, each matched by its logger and its text; everything else passes unchanged.

- LeRobot's video-decoder fallback. ``lerobot.utils.import_utils.get_safe_default_video_backend`` imports
  torchcodec each time a dataset or a ``DatasetConfig`` is made; where torchcodec cannot load FFmpeg's
  libraries (no system FFmpeg 4-8) it logs a WARNING whose message is torchcodec's whole error, about 90 lines
  of loading tracebacks, once per call (a command makes several), and falls back to pyav. The fallback is
  fine for our data (images by default; pyav decodes our videos). The filter keeps the warning but makes it one
  line, once per process; ``ARIEL_TRACEBACK=1`` keeps torchcodec's full message.
- The SVT-AV1 encoder's warnings. LeRobot encodes videos (``--use_videos=true``) with libsvtav1, whose C code
  writes ``Svt[warn]: ...`` lines straight to stderr, four or more per video at our frame sizes: the preset
  LeRobot asks for (12) is mapped to one this build has (10); AQ mode, restoration filtering and TPL are turned
  off for frames this small; thread priorities cannot be set in a container. None says anything is wrong with
  the video. SVT-AV1 reads its log level from ``SVT_LOG`` when an encoder starts (1 = errors only); we set it to
  1 unless the user set it (``SVT_LOG=2`` brings the warnings back). Our spawned workers inherit it.

Bottom-level on purpose: this module imports nothing from the package or from LeRobot.
"""

from __future__ import annotations

import logging
import os

SVT_LOG_LEVEL = "1"  # SVT-AV1: 0 fatal, 1 error, 2 warn (its default), 3 info, 4 debug
DECODER_LOGGER = "lerobot.utils.import_utils"  # where get_safe_default_video_backend logs
_TORCHCODEC_UNLOADABLE = "'torchcodec' is installed but cannot be loaded"
DECODER_FALLBACK_LINE = (
    "torchcodec cannot load FFmpeg's libraries (is FFmpeg 4-8 installed?): LeRobot decodes videos with pyav "
    "instead (ARIEL_TRACEBACK=1 shows torchcodec's error)"
)


def _wants_full_messages() -> bool:
    return os.environ.get("ARIEL_TRACEBACK", "").strip().lower() not in ("", "0", "false", "no")


class _DecoderFallbackFilter(logging.Filter):
    """LeRobot's torchcodec-fallback warning as :data:`DECODER_FALLBACK_LINE`, at most once per process."""

    def __init__(self) -> None:
        super().__init__()
        self.reported = False

    def filter(self, record: logging.LogRecord) -> bool:
        try:
            message = record.getMessage()
        except Exception:  # a malformed record is not ours to judge
            return True
        if _TORCHCODEC_UNLOADABLE not in message or _wants_full_messages():
            return True
        if self.reported:
            return False
        self.reported = True
        record.msg, record.args = DECODER_FALLBACK_LINE, ()
        record.exc_info = record.exc_text = record.stack_info = None
        return True


_decoder_filter = _DecoderFallbackFilter()


def install() -> None:
    """Add the filters and set SVT-AV1's log level (idempotent)."""
    os.environ.setdefault("SVT_LOG", SVT_LOG_LEVEL)
    logger = logging.getLogger(DECODER_LOGGER)
    if _decoder_filter not in logger.filters:
        logger.addFilter(_decoder_filter)


def mute_decoder_fallback() -> None:
    """No fallback line from this process: for a collection worker (the parent, whose messages the user reads,
    says it when it reads the merged dataset)."""
    install()
    _decoder_filter.reported = True
