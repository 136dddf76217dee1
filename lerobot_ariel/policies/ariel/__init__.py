"""The ``ariel`` policy: task-conditioned AWAC (work in progress: the loss terms)."""
