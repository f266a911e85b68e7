"""Simulated kinesthetic teaching of the FR3 in MuJoCo.

``fr3`` holds the robot (kinematics, limits, the MJCF model), ``skills`` the nominal
paths of the thesis' skills, ``demonstrator`` how people move the hand along them, and
``teaching`` the physics that turns a hand motion into 1 kHz robot state.
"""
