"""The nonlinear map model: the map and its kernel (model.py), its GPU kernel (gpu.py) and the
runner that chooses between them (runner.py)."""
