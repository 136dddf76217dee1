"""Dataset tools of lerobot-ariel (``ariel-dataset``), installed as ``lerobot_ariel.dataset_tools``."""
