"""Console scripts (``ariel-*``)."""
