"""screw_vehicle_sim: a screw-propelled vehicle in granular media (DEM + rigid body + ROS 2)."""

__version__ = "0.1.0"
