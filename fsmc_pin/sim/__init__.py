"""The simulation layer: ``simulate(plant, controller, reference) -> Result``, references, metrics."""
