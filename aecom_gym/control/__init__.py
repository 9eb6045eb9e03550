"""Model-based controllers that run inside the envs (the UAV flight controller)."""

from aecom_gym.control.flight import FlightParams, SlidingModeFlightController

__all__ = ["FlightParams", "SlidingModeFlightController"]
