"""Run metrics per concern (state and torques, WBC tracking, locomotion, manipulation, centre of pressure)."""
