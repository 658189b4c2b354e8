"""A fixed-size ring of sample rows: what the monitor keeps to cut moves out of live."""

import numpy as np


class SampleBuffer:
    """
    The latest ``capacity`` rows of a series, for the monitor to cut moves out of live.

    Rows are stored in a preallocated ring, so appending at 1 kHz allocates nothing.
    """

    def __init__(self, width, capacity):
        self._rows = np.full((capacity, width), np.nan)
        self._next = 0
        self._full = False

    def append(self, row):
        self._rows[self._next] = row
        self._next = (self._next + 1) % len(self._rows)
        self._full = self._full or self._next == 0

    @property
    def latest(self):
        """Return the last row appended (NaN before the first)."""
        return self._rows[self._next - 1]

    @property
    def oldest(self):
        """Return the oldest row still held (NaN before the first)."""
        return self._rows[self._next if self._full else 0]

    def rows(self):
        """Return every row held, oldest first (a copy)."""
        if not self._full:
            return self._rows[:self._next].copy()
        return np.concatenate([self._rows[self._next:], self._rows[:self._next]])
