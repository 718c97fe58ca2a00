"""The AnyUser network (torch): encoder protocols, fusion, π_HL, losses, checkpoints, training.

Importing this package does not import torch; its modules do, when used.
"""
