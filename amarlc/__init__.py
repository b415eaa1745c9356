"""amarlc: assured multi-agent reinforcement learning, from mission requirements to verified policies."""

__version__ = "0.1.0"
