"""How an estimate is scored against the exact truth: errors, alignment, statistics, NEES."""
