"""The benchmark suite (``uavform suite``): task families at rising difficulty, a leaderboard
and failure forensics (docs/suite.md). Importing the package does no work."""
