"""Policies of lerobot-ariel."""
