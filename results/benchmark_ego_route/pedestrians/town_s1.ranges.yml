layouts: [grid]
lanes: [1, 2]
lane_width: [3.2, 3.2]
block_length: [90.0, 110.0]
grid_junctions: [4, 4]
curved_share: [0.0, 0.0]
sidewalks: 1.0
lefthand: 0.0
traffic_lights: 1.0
roundabout_share: [0.0, 0.0]
