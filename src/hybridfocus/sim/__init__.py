"""hybridfocus.sim"""
