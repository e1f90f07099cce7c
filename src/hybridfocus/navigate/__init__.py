"""hybridfocus.navigate"""
