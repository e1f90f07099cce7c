"""hybridfocus.focus"""
