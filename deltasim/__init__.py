"""deltasim: Delta-IRIS world models as Gymnasium simulators."""
