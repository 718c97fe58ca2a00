"""Training and evaluating the AnyUser network on HouseholdSketch-Sim (torch, imported lazily).

A layer above :mod:`anyuser.dataset` (which it reads) and :mod:`anyuser.model` (the network the
learned policy runs): the policy never depends on the dataset code.
"""
