"""Simulated kinesthetic teaching of the FR3 in MuJoCo.

``skills`` holds the nominal paths of the thesis' skills, ``demonstrator`` how people move
the hand along them, ``teaching`` the physics that turns a hand motion into 1 kHz robot
state (on the robot of ``skillbank.robot``), and ``plan`` and ``session`` the session plans
and their simulation into recordings.
"""
