"""husky_sim.control"""
