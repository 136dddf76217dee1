"""Data files of lerobot-ariel (task registry, training recipes), installed as ``lerobot_ariel.configs``."""
