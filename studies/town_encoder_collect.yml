# Frames for the town encoder (studies/town_encoder.sh): a traffic mix, a density drawn
# per episode [vehicles / km], so that the lead-vehicle affordance and the vehicle
# class occur.
traffic: {mix: [0, 10, 30]}
