"""Missions: the item model, mission files, the checks, the summary and the NED plan."""
