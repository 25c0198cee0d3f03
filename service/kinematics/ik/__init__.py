"""Inverse kinematics over HTTP: cable lengths, sag and tensions for poses (``POST …/ik``)."""
