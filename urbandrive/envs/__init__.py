"""Gymnasium environments."""

from urbandrive.envs.lane_follow import LaneFollowEnv

__all__ = ["LaneFollowEnv"]
