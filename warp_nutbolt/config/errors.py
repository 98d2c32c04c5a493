"""The one error type for a configuration value out of its allowed set or range, shared by the
task's configuration (config/sim.py, config/task.py) and the learner's (learners/ppo/config.py); the CLI
turns it into exit status 2."""


class ConfigError(ValueError):
    """A configuration field holds a value outside its allowed set or range."""
