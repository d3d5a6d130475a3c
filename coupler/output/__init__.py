"""What a run leaves behind: stage files under ``CASE/snow/`` and pictures."""
