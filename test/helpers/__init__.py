"""Helpers of the tests: the ROS tests' node programs (run as processes, imported for their
data) and a frozen copy of the particle filters' numerics (``frozen_particle_filters``)."""
