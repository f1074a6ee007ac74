"""FMU definitions of gearfmu (one module per FMU) and the adapters they share."""
