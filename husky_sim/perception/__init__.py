"""husky_sim.perception"""
