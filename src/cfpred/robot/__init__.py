"""The real-robot system: driver and camera interfaces, their simulated and Franka implementations, safety,
the taught target and success from classifiers."""
