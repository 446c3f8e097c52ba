# A route each episode, which the scripted driver follows and SUMO drives too
# (route.in_sumo, the default): SUMO's vehicles see the ego's approach to the next junction
# and give way where its move has priority. For evaluate.py benchmark --config.
route: {enabled: true}
