"""What is read from logs: metrics, log comparison, figures, replays and the golden-log helper."""
