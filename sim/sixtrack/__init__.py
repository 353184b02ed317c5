"""Six-track robot in PyBullet: robot, terrain-aware planner, controllers and scenarios."""
