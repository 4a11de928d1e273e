"""husky_sim.sim"""
