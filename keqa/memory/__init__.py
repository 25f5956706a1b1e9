"""Memory in PostgreSQL: a run's voxels (free space, occupancy, per-category scores and point
extents), the agent's path, and the objects and relations clustered from the voxels — the same
shape as the ground-truth scene graph, so one answer program runs on either.

``store`` writes and reads runs (one frame = one transaction); ``objects`` clusters voxels into
perceived objects and computes their relations with the ground truth's predicates; ``scan``
drives the simulator through a full scan; ``export`` writes point clouds and top-down images.
"""
