"""hybridfocus.io"""
