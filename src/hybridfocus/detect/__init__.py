"""hybridfocus.detect"""
