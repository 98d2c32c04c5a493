"""warp_nutbolt: a batched UR5e + Hand-E nut-unscrewing simulator on NVIDIA Warp and Newton."""

from warp_nutbolt.config.sim import ConfigError, SimConfig

__all__ = ["ConfigError", "SimConfig", "make_env"]
__version__ = "0.1.0"


def make_env(*args, **kwargs):
    """Build the batched unscrewing task (see `warp_nutbolt.tasks.make_env.make_env`); imports torch on first use."""
    from warp_nutbolt.tasks.make_env import make_env as _make_env

    return _make_env(*args, **kwargs)


def _register_gymnasium_ids() -> None:
    """`import warp_nutbolt` makes `gymnasium.make_vec("WarpNutbolt/...")` work (tasks/gymnasium_ids.py)."""
    try:
        from warp_nutbolt.tasks.gymnasium_ids import register_all
    except ImportError:  # gymnasium missing: everything but the Gymnasium ids still works
        return
    register_all()


_register_gymnasium_ids()
