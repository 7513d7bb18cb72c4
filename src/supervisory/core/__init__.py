"""The core vocabulary: switched systems, partitions, supervisors, results, the log checker."""
