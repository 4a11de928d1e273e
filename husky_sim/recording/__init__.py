"""husky_sim.recording"""
