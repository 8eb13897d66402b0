"""A procedural walker on the CMU Motionbuilder rig: a synthetic gait data set with ground-truth factors."""
