"""The benchmark protocol: the task suite and the on-disk layout of a sweep's trials."""
