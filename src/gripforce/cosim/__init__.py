"""Co-simulation: gripforce's controllers and estimators in the loop of an independent physics engine.

``gripforce.cosim.mjcf`` writes the MuJoCo model (MJCF) of a gripper, a workpiece and a gap; it needs nothing
beyond gripforce. ``gripforce.cosim.mujoco`` loads and steps it and closes the loop; it needs the optional
``mujoco`` package (``pip install gripforce[mujoco]``). See docs/mujoco.md.
"""
