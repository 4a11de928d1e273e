"""husky_sim.planning"""
