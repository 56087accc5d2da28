"""Result directories: atomic publication, the lock, manifests and result tables."""
