"""Measured moves: records of what was received, segmentation, shaking metrics, bags."""
