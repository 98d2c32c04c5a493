"""warp_nutbolt: a batched UR5e + Hand-E nut-unscrewing simulator on NVIDIA Warp and Newton."""

from warp_nutbolt.config import ConfigError, SimConfig

__all__ = ["ConfigError", "SimConfig", "make_env"]
__version__ = "0.1.0"


def make_env(*args, **kwargs):
    """Build the batched unscrewing task (see `warp_nutbolt.env.make_env`); imports torch on first use."""
    from warp_nutbolt.env import make_env as _make_env

    return _make_env(*args, **kwargs)
