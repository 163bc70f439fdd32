"""One training run: agents, presets, the SB3 and JAX backends, the report (``train.py``)."""
