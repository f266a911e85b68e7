"""The Franka Research 3: its kinematics, limits and MuJoCo model (``fr3.py`` + ``fr3.xml``)."""
