"""Tasks: one package per task (env glue, demonstrator, skill library, planning-state maps, metrics);
the library packages stay task-agnostic."""
