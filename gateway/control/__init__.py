"""The controller core: kinematics, trajectories, motions, run modes and safety.

Nothing here touches Zenoh or MuJoCo: the core reads joint states and writes joint
torques through the backend's narrow interface, at the loop rate.
"""
