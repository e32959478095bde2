"""The on-disk formats: hand clips, robot trajectories, stream bundles."""
