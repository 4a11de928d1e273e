"""husky_sim.navigation"""
