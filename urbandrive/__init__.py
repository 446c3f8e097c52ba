"""urbandrive: learning to drive in SUMO towns from camera frames."""

from gymnasium.envs.registration import register

__version__ = "0.2.0"  # as in pyproject.toml (tests/test_package.py checks)

# net: one town or several, as urbandrive.towns reads them (a name, a path, procedural_N,
# procedural_A-B, a list)
register(id="urbandrive/LaneFollow-v0", entry_point="urbandrive.envs.town_pool:make_lane_follow")
# The same task with SUMO background traffic at the town's default density
# (traffic.density vehicles per km of drivable lane); pass traffic={...} to change it.
register(id="urbandrive/LaneFollowTraffic-v0",
         entry_point="urbandrive.envs.town_pool:make_lane_follow",
         kwargs={"traffic": {"vehicles": "auto"}})
# The same task with a route to follow (urbandrive.route): a command for the next
# junction and the next junction exits in info["route"], and the infraction off_route.
register(id="urbandrive/RouteFollow-v0",
         entry_point="urbandrive.envs.town_pool:make_lane_follow",
         kwargs={"route": {"enabled": True}})
