# rl: filled in by the RL issue.
