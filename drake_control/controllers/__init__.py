"""The chapter's laws as Drake systems: joint space (`joint`, 7.1), task space
(`task`, 7.2), the force loop's admittance and composition (`force`, 7.3), on
their common base (`base`), with the null-space posture of redundant arms
(`null_space`), the gains (`gains`) and a digital output stage
(`sample_and_hold`)."""
