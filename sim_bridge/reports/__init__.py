"""The lab's reports: results tables, README sections, figures, statistics and recorded runs, read from result files."""
