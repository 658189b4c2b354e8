"""Measuring the shaking: moves, tares, metrics and the live shaking wrench."""
