"""Looking at a run: the Foxglove and PlotJuggler layouts (pure) and the live Foxglove view (sm_view)."""
