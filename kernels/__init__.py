"""Warp kernels of warp_nutbolt: they import only warp (a test checks it)."""
