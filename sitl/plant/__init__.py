"""Plants: the simulated aircraft's flight dynamics."""
