"""Map data: OpenStreetMap extracts parsed into local metres, below both the world builder
(husky_sim.sim) and the planners (husky_sim.planning)."""
