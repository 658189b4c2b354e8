"""The base of every refusal the package makes, so callers catch refusals and nothing else."""


class DeltaBalanceError(ValueError):
    """
    Input that the package refuses: a description, move, trajectory, bag or parameter.

    A ValueError for callers that catch those; the package itself catches only this class,
    so that a bug (a numpy ValueError, say) is never reported as a polite refusal.
    """
