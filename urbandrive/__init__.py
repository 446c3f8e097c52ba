"""urbandrive: learning to drive in SUMO towns from camera frames."""

from gymnasium.envs.registration import register

__version__ = "0.2.0"  # as in pyproject.toml (tests/test_package.py checks)

register(id="urbandrive/LaneFollow-v0", entry_point="urbandrive.envs.lane_follow:LaneFollowEnv")
# The same task with SUMO background traffic at the town's default density
# (traffic.density vehicles per km of drivable lane); pass traffic={...} to change it.
register(id="urbandrive/LaneFollowTraffic-v0",
         entry_point="urbandrive.envs.lane_follow:LaneFollowEnv",
         kwargs={"traffic": {"vehicles": "auto"}})
