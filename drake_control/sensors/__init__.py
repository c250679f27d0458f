"""What is measured: the wrist force/torque sensor (`wrist`), the welds'
reaction forces read once per step (`weld_reaction`), and the ground truth
of the contact for logging only (`ground_truth`)."""
