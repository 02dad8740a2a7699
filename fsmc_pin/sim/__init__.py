"""The simulation layer: ``simulate(plant, controller, reference)`` -> Result, metrics."""
