"""husky_sim.experiments"""
