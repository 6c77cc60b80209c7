"""World generation: unseen variants of the rooms world and trap worlds (issue 9)."""
