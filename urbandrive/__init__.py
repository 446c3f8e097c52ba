"""urbandrive: learning to drive in SUMO towns from camera frames."""

from gymnasium.envs.registration import register

__version__ = "0.1.0"

register(id="urbandrive/LaneFollow-v0", entry_point="urbandrive.envs.lane_follow:LaneFollowEnv")
