"""Tasks: each folder holds one task's environment (or its glue to one), demonstrator, skill library,
planning-state encoder and metrics; the library packages stay task-agnostic.

Importing a task package registers its Gymnasium environment under the ``skillweave/`` namespace.
"""
