"""What a move did: metrics, frame response figures and their plots."""
