"""Torch-free inference: the edge pointer's forward pass and search in NumPy.

``import torch`` alone takes seconds on a small CPU, longer than a whole plan.
This package runs a stored edge-pointer model (:mod:`app.translator.models.edge_pointer`)
without torch, from the same model folder, so that a one-shot ``navplan plan``
starts fast. It gives the plans the torch model gives (checked by
``tests/test_lite.py``); training and the behavior decoders stay torch-only.

Modules: :mod:`app.lite.torchfile` reads the weights, :mod:`app.lite.edge_pointer`
holds the network and its search, :mod:`app.lite.translator` the planning API.
"""
