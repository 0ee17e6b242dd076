"""The imitation environment (mjlab manager-based task) of the MyoLeg human policy.

Import submodules directly; this package imports nothing heavy so `--help` paths stay fast.
Entry points: `imitation_env_cfg.ImitationTaskConfig`, `imitation_env_cfg.make_imitation_env`,
`layout.split_observation`, `MotionCommand.skill_id` (env.command_manager.get_term("motion")).
"""
