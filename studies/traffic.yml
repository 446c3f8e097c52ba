# Env overrides for driving in traffic (issue 18): each episode draws the benchmark's empty,
# regular or dense traffic (0, 5 or 15 SUMO vehicles per km of lane), and a collision costs
# 50 (the progress of 50 m driven). Everything else is the pipeline's default.
#   python train.py pipeline --config studies/traffic.yml --seed N
traffic: {mix: [0.0, 5.0, 15.0]}
reward: {weights: {collision: -50.0}}
