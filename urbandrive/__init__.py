"""urbandrive: learning to drive in SUMO towns from camera frames."""

from gymnasium.envs.registration import register

__version__ = "0.2.0"  # as in pyproject.toml (tests/test_package.py checks)

# net: one town (a bundled name or a path), or a pool: a list of them, or
# {"procedural": {"seeds": [first, last]}} (urbandrive.envs.town_pool)
register(id="urbandrive/LaneFollow-v0", entry_point="urbandrive.envs.town_pool:make_lane_follow")
# The same task with SUMO background traffic at the town's default density
# (traffic.density vehicles per km of drivable lane); pass traffic={...} to change it.
register(id="urbandrive/LaneFollowTraffic-v0",
         entry_point="urbandrive.envs.town_pool:make_lane_follow",
         kwargs={"traffic": {"vehicles": "auto"}})
