"""The ``ariel`` policy: task-conditioned AWAC (``--policy.type=ariel``)."""

from .configuration_ariel import ARIELConfig, ARIELConfigError
from .modeling_ariel import ARIELPolicy, UnknownTaskError
from .processor_ariel import make_ariel_pre_post_processors

__all__ = ["ARIELConfig", "ARIELConfigError", "ARIELPolicy", "UnknownTaskError", "make_ariel_pre_post_processors"]
