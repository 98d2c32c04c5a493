"""warp_nutbolt: a batched UR5e + Hand-E nut-unscrewing simulator on NVIDIA Warp and Newton."""

from warp_nutbolt.config import ConfigError, SimConfig

__all__ = ["ConfigError", "SimConfig"]
__version__ = "0.1.0"
