"""Small tasks of their own (env, skill library, demonstrator, encoder, metrics) built for one question each."""
