# The simulated lab rig (scenes, truth, the `sim` camera backend) links drivers and
# render; its sources arrive with the simulator.
