"""Imitation of the scripted expert: behaviour cloning and DAgger/DART."""
