"""How well each prior skill of an offline ariel policy does a new target task, before any online phase: each
prior task vector held fixed, and the initial mixtures (the implementation is
``lerobot_ariel.experiments.prior_skills``, which a sweep's jobs run; this keeps the script beside the others).

    python benchmarks/learning/prior_skills_on_target.py --policy outputs/ariel_state/checkpoints/last/pretrained_model \
        --prior data/prior_state --task lego_in_pot --episodes 40 [--registry my_tasks.yaml] [--json rows.json]
"""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")  # local datasets only; before LeRobot reads it at import

from lerobot_ariel.experiments.prior_skills import main  # noqa: E402

if __name__ == "__main__":
    main()
