"""Tasks: each folder holds one task's environment, demonstrator, skill library, encoder and metrics.

Importing a task package registers its Gymnasium environment under the ``skillweave/`` namespace.
"""
