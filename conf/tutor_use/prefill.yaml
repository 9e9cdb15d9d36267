# The tutor acts alone for the session's first K steps (its transitions fill the replay
# buffer first); the agent explores by its own rule after.
name: prefill
steps: 1000            # K
