"""The seven-joint KUKA LWR IV: robot, symbolic dynamics, 3-D paths, contact, station.

Groundwork for the n-joint OCP: every piece here works for any serial chain of revolute
joints parsed from a URDF (the planar two-joint arm included), in the robot's base frame.
"""
