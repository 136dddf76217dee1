"""Pre- and post-processors of the ``ariel`` policy.

LeRobot's default pipeline does what ARIEL needs: batch dimension, device, normalisation by the
config's ``normalization_mapping`` (images stay in [0, 1], state vectors are standardised, actions are
already in [-1, 1]) and back. The task strings pass through to the policy, which maps them to its task
vectors. Built here so that LeRobot's factory finds ``make_ariel_pre_post_processors`` and so that the
pipelines save and load with the policy (``policy_preprocessor.json`` and its state files).
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.processor import PolicyAction, PolicyProcessorPipeline, make_default_pre_post_processors

from ...dataset_schema import next_key
from .configuration_ariel import ARIELConfig
from .modeling_ariel import check_finite_stats, trained_features


def make_ariel_pre_post_processors(
    config: ARIELConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    if dataset_stats is not None:
        # NaN statistics would normalise every input to NaN: refused here too, for callers without the dataset
        check_finite_stats(dataset_stats, trained_features(config), "the dataset statistics")
        # s' columns (observation.next_*) are normalised exactly like s, not with their own (shifted) stats
        dataset_stats = dict(dataset_stats)
        for key in config.state_keys():
            if key in dataset_stats and next_key(key) in (config.input_features or {}):
                dataset_stats[next_key(key)] = dataset_stats[key]
    return make_default_pre_post_processors(config, dataset_stats, normalizer_device=config.device)
