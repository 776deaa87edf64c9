"""Flying a controller: plants, the closed loop, the two backends, tracking and metrics."""
