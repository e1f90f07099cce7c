"""hybridfocus.viz"""
