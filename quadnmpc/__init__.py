"""quadnmpc: terminal-cost-free NMPC for multi-rotors. The version is the C library's (setup.py)."""
from importlib.metadata import version as _version

__version__: str = _version("quadnmpc")
