"""Synthetic mini dataset in the real AMASS and GRAB file formats (see docs/mini_data.md)."""

from pdc.data.mini.generate import MiniDataConfig, generate_mini

__all__ = ["MiniDataConfig", "generate_mini"]
