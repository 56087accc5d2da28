"""The baselines outside the paper: LQR and NMPC (IPOPT, FATROP, real-time iteration), and their symbolic models."""
