"""hybridfocus.mapping"""
