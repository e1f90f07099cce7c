"""hybridfocus.topics"""
