"""Bags and live topics: the recorder node (sm_record) and the player node (sm_replay)."""
