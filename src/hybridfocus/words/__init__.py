"""hybridfocus.words"""
